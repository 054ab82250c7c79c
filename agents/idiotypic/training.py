"""Offline optimisation of the idiotypic network's mappings with CMA-ES (the paper's "independent program that
optimises the network structure offline, updating the paratope mapping table"; ``docs/training.md``).

- **What is optimised**: the paratope affinities (12 × 9), the idiotope affinities (12 × 12 without the diagonal)
  or both, as one real vector, each entry kept within ``[lower, upper]`` by CMA-ES's own bound handling.
- **Fitness**: the paper's L_f of a *run*, ``1 / (Σ L_t + Σ L_c)`` over its cycles, averaged over a training set
  of seeds × scenarios. Every candidate of a generation is scored on the same seeds (common random numbers), so
  differences between candidates are differences of mappings, not of luck; with ``batch`` set, each generation
  draws its seeds afresh from the training pool (from the training seed), and at the end the best candidate seen
  and the final search mean are scored on the whole pool (or its first ``select`` seeds) and the better is kept.
- **Plateaus**: L_f changes only when another antibody wins somewhere, so it is piecewise constant in the
  affinities. CMA-ES ranks candidates and adapts its step size; a first step ``sigma0`` of the order of the
  affinity differences that decide winners (1.0 by default) and a population of ten or more keep samples on
  different plateaus, and the step size grows again when a generation's candidates all tie.
- **Machinery**: candidate evaluations are tasks on the same executors as ``immunav bench`` (worker processes,
  or Ray); the optimiser's whole state (CMA-ES and its random generator, the history, the best so far) is written
  after every generation, atomically, so a killed run resumes from its last generation and ends exactly as an
  uninterrupted one.
"""

from __future__ import annotations

import dataclasses
import json
import math
import statistics
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from immunav.framework import N_ANTIGENS, N_BEHAVIOURS, ConfigError, make_config, run_cycles
from immunav.framework.batch import Executor, cached_simulation, make_executor, parse_spec
from immunav.framework.batch.summary import wilson_interval

from .arbiter import IdiotypicArbiter, IdiotypicConfig
from .mappings import Mapping, MappingError, default_mapping, naive_mapping
from .train_state import (
    STATE_FORMAT,
    STATE_VERSION,
    TrainError,
    TrainStateError,
    _check_generations,
    _is_vector,
    _load,
    _save,
    completed_generations,
)

__all__ = [
    "PARAMETER_SETS",
    "TrainSettings",
    "TrainResult",
    "TrainError",
    "TrainStateError",
    "train",
    "encode",
    "decode",
    "initial_mapping",
    "evaluate",
    "evaluate_mapping",
    "completed_generations",
    "check_settings_against",
    "judged_cells",
]

PARAMETER_SETS = ("paratope", "idiotope", "both")


@dataclass(frozen=True)
class TrainSettings:
    """Everything that decides a training run's result (a resumed run must have the same)."""

    optimise: str = "paratope"
    init: str = "hand"  # hand | naive | random | a mapping file
    init_seed: int = 0
    lower: float = -10.0
    upper: float = 10.0
    sigma0: float = 1.0
    popsize: int = 10
    generations: int = 10
    seed: int = 0
    scenarios: tuple[str, ...] = ("one-door-v0",)
    seeds: tuple[int, ...] = tuple(range(1000, 1010))
    batch: int | None = None
    select: int | None = None  # training seeds the final choice is scored on (the first ones; None: all)
    arbiter_options: dict[str, Any] = field(default_factory=dict)
    sim: dict[str, Any] = field(default_factory=dict)  # a SimConfig as sim_config_to_dict gives it

    def __post_init__(self) -> None:
        if self.optimise not in PARAMETER_SETS:
            raise TrainError(f"unknown parameter set {self.optimise!r}; valid: {', '.join(PARAMETER_SETS)}")
        if not (math.isfinite(self.lower) and math.isfinite(self.upper) and self.lower < self.upper):
            raise TrainError(f"bounds must be finite with lower < upper, got {self.lower}, {self.upper}")
        if not (math.isfinite(self.sigma0) and self.sigma0 > 0):
            raise TrainError(f"sigma0 must be a finite number > 0, got {self.sigma0}")
        if self.popsize < 2:
            raise TrainError(f"popsize must be >= 2, got {self.popsize}")
        if self.generations < 1:
            raise TrainError(f"generations must be >= 1, got {self.generations}")
        if not self.seeds or not self.scenarios:
            raise TrainError("training needs at least one seed and one scenario")
        if self.select is not None and not 1 <= self.select <= len(self.seeds):
            raise TrainError(f"select must be between 1 and the {len(self.seeds)} training seeds, got {self.select}")
        if self.batch is not None and not 1 <= self.batch <= len(self.seeds):
            raise TrainError(f"batch must be between 1 and the {len(self.seeds)} training seeds, got {self.batch}")
        if "learn" in self.arbiter_options and str(self.arbiter_options["learn"]).lower() in ("true", "1", "yes"):
            raise TrainError(
                "the candidates are scored with on-line learning off (learn=false): the offline "
                "search optimises the starting mapping, learning may be switched on when it is used"
            )

    @property
    def dimensions(self) -> int:
        return len(_entries(self.optimise))

    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["scenarios"], d["seeds"] = list(self.scenarios), list(self.seeds)
        return d


@dataclass
class TrainResult:
    """The mapping found, how it was found, and the starting one (for comparison)."""

    best: Mapping
    start: Mapping
    best_fitness: float  # on the whole training pool
    start_fitness: float
    history: list[dict[str, Any]]
    evaluations: int
    settings: TrainSettings


# ---------------------------------------------------------------------------------------------- encoding
def _entries(optimise: str) -> list[tuple[str, int, int]]:
    """The matrix entries a parameter set optimises: ("paratope", i, p) and ("idiotope", j, i) with j != i."""
    out: list[tuple[str, int, int]] = []
    if optimise in ("paratope", "both"):
        out += [("paratope", i, p) for i in range(N_BEHAVIOURS) for p in range(N_ANTIGENS)]
    if optimise in ("idiotope", "both"):
        out += [("idiotope", j, i) for j in range(N_BEHAVIOURS) for i in range(N_BEHAVIOURS) if i != j]
    return out


def encode(mapping: Mapping, optimise: str) -> np.ndarray:
    """The mapping's entries of a parameter set as one vector."""
    return np.array([getattr(mapping, m)[a, b] for m, a, b in _entries(optimise)], dtype=float)


def decode(vector: Sequence[float], base: Mapping, optimise: str) -> Mapping:
    """``base`` with the entries of a parameter set taken from ``vector`` (the reasons are dropped: they explain
    the hand-designed numbers, not these)."""
    m = base.copy()
    for (matrix, a, b), v in zip(_entries(optimise), vector, strict=True):
        getattr(m, matrix)[a, b] = float(v)
    m.paratope_why, m.idiotope_why = {}, {}
    return m


def initial_mapping(
    init: str, behaviour_set: str, seed: int = 0, bounds: tuple[float, float] = (-10.0, 10.0)
) -> Mapping:
    """``hand`` (the shipped mapping of the behaviour set), ``naive`` (small random affinities), ``random``
    (uniform within the bounds) or a mapping file, which must fit the behaviour set."""
    try:
        if init == "hand":
            return default_mapping(behaviour_set)
        if init == "naive":
            return naive_mapping(seed)
        if init == "random":
            rng = np.random.default_rng(seed)
            lo, hi = bounds
            return Mapping(
                rng.uniform(lo, hi, (N_BEHAVIOURS, N_ANTIGENS)),
                np.zeros((N_BEHAVIOURS, N_BEHAVIOURS)),
                f"random: uniform [{lo}, {hi}) paratope affinities from seed {seed}, no idiotope",
            )
        m = Mapping.load(init)
        m.require_set(behaviour_set, init)
        return m
    except MappingError as exc:
        raise TrainError(str(exc)) from None


# ---------------------------------------------------------------------------------------------- evaluation
def evaluate(item: dict[str, Any]) -> dict[str, Any]:
    """One run of one candidate mapping: the worker task (top level, so processes and Ray can import it).

    ``item``: ``mapping`` (a mapping dict), ``arbiter_options``, ``scenario`` (a spec), ``seed``, ``sim``.
    """
    mapping = Mapping.from_dict(item["mapping"], "candidate")
    arb = IdiotypicArbiter(make_config(IdiotypicConfig, item["arbiter_options"], owner="arbiter idiotypic"), mapping)
    name, options = parse_spec(item["scenario"])
    with cached_simulation(name, options, item["sim"]) as sim:  # a run that raises drops its client
        m = run_cycles(sim.scenario, arb, int(item["seed"]), sim.config, sim=sim).metrics
    return {
        "fitness": m.fitness,
        "passes": m.passes,
        "cycles": m.cycles,
        "collisions": m.collisions,
        "pass_times": m.pass_times,
    }


def _run_all(executor: Any, items: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Every item's result, in the items' order; a task that raised stops the training with its error."""
    keyed = [{**it, "_k": k} for k, it in enumerate(items)]
    out: list[dict[str, Any] | None] = [None] * len(items)
    for o in executor.imap_unordered(_evaluate_keyed, keyed):
        if not o.ok:
            raise RuntimeError(f"an evaluation failed ({o.item['scenario']}, seed {o.item['seed']}): {o.error}")
        out[o.item["_k"]] = o.value
    return out  # type: ignore[return-value]


def _evaluate_keyed(item: dict[str, Any]) -> dict[str, Any]:
    return evaluate({k: v for k, v in item.items() if k != "_k"})


def _items(
    mapping: Mapping,
    s: TrainSettings,
    scenarios: Sequence[str],
    seeds: Sequence[int],
    sim: dict[str, Any] | None = None,
) -> list[dict]:
    md = mapping.to_dict()
    return [
        {
            "mapping": md,
            "arbiter_options": {**s.arbiter_options, "learn": False},
            "scenario": scen,
            "seed": seed,
            "sim": s.sim if sim is None else sim,
        }
        for scen in scenarios
        for seed in seeds
    ]


def _mean_fitness(results: list[dict[str, Any]]) -> float:
    return statistics.fmean(r["fitness"] for r in results)


def evaluate_mapping(
    mapping: Mapping,
    settings: TrainSettings,
    scenarios: Sequence[str],
    seeds: Sequence[int],
    executor: Any,
    learn: bool = False,
    sim: dict[str, Any] | None = None,
) -> dict[str, dict[str, Any]]:
    """Per scenario: runs, cycles passed with a 95 % Wilson interval, mean time per pass, collisions per run, mean
    run L_f with a 95 % t-interval (and the L_f of every run, for tests between mappings). ``sim`` (a SimConfig
    dict) replaces the training settings', e.g. to judge at the full time limit; ``learn`` switches on-line
    reinforcement on for the runs judged."""
    from scipy.stats import t

    items = _items(mapping, settings, scenarios, seeds, sim)
    if learn:
        for it in items:
            it["arbiter_options"] = {**it["arbiter_options"], "learn": True}
    results = _run_all(executor, items)
    out: dict[str, dict[str, Any]] = {}
    for k, scen in enumerate(scenarios):
        rs = results[k * len(seeds) : (k + 1) * len(seeds)]
        fit = [r["fitness"] for r in rs]
        cycles, passes = sum(r["cycles"] for r in rs), sum(r["passes"] for r in rs)
        times = [x for r in rs for x in r["pass_times"]]
        m = statistics.fmean(fit)
        half = float(t.ppf(0.975, len(fit) - 1)) * statistics.stdev(fit) / math.sqrt(len(fit)) if len(fit) > 1 else 0.0
        lo, hi = wilson_interval(passes, cycles)
        out[scen] = {
            "runs": len(rs),
            "cycles": cycles,
            "passes": passes,
            "pass_rate": passes / cycles if cycles else 0.0,
            "pass_rate_ci": [lo, hi],
            "mean_pass_time_s": statistics.fmean(times) if times else None,
            "collisions_per_run": statistics.fmean(r["collisions"] for r in rs),
            "mean_fitness": m,
            "fitness_ci": [max(0.0, m - half), m + half],  # L_f >= 0: a t-interval on few runs is clipped at 0
            "fitness": fit,
        }
    return out


def judged_cells(b: dict[str, Any]) -> list[str]:
    """One scenario's figures from :func:`evaluate_mapping` as table cells: passed (95 % CI), time per pass,
    collisions per run, mean L_f (95 % CI)."""
    lo, hi = b["pass_rate_ci"]
    return [
        f"{b['passes']}/{b['cycles']} ({100 * lo:.0f}–{100 * hi:.0f} %)",
        "-" if b["mean_pass_time_s"] is None else f"{b['mean_pass_time_s']:.1f} s",
        f"{b['collisions_per_run']:.2f}",
        f"{b['mean_fitness']:.4f} ({b['fitness_ci'][0]:.4f}–{b['fitness_ci'][1]:.4f})",
    ]


# ---------------------------------------------------------------------------------------------- the search
class _Randn:
    """CMA-ES's normal samples from a generator of its own (a resumed run, replaying the stored generations, draws
    the same candidates), instead of the global ``numpy.random`` state."""

    def __init__(self, seed: int) -> None:
        self.rng = np.random.default_rng([seed, 7_919])

    def __call__(self, *shape: int) -> np.ndarray:
        return self.rng.standard_normal(shape)


def _batch_seeds(s: TrainSettings, generation: int) -> list[int]:
    if s.batch is None:
        return list(s.seeds)
    rng = np.random.default_rng([s.seed, generation])
    return sorted(int(x) for x in rng.choice(np.array(s.seeds), size=s.batch, replace=False))


def _replayed_es(path: Path, state: dict[str, Any], settings: TrainSettings) -> Any:
    """The optimiser after the stored generations: made anew as :func:`_new_state` makes it and told each
    generation's scores again. Its sampling is seeded, so it asks the stored candidates again; a state whose
    candidates differ was not made by these settings (or was edited) and is refused."""
    es = _new_es(np.clip(np.array(state["x0"], dtype=float), settings.lower, settings.upper), settings)
    for g, gen in enumerate(state["generations"]):
        xs = es.ask()
        if not np.allclose(np.array(xs), np.array(gen["x"], dtype=float), rtol=1e-9, atol=1e-12):
            raise TrainStateError(
                f"the training state {str(path)!r}: the candidates of generation {g} are not those these "
                f"settings draw (an edited or foreign state)"
            )
        es.tell(xs, [-float(f) for f in gen["f"]])
    return es


_DEPRECATED_EXECUTOR_KEYWORDS = ("backend", "workers", "ray_address")
_warned: set[str] = set()


def train(
    settings: TrainSettings,
    state_path: str | Path,
    *,
    resume: bool = False,
    executor: Executor | None = None,
    on_generation: Callable[[dict[str, Any]], None] | None = None,
    **deprecated: Any,
) -> TrainResult:
    """Run (or resume) CMA-ES for ``settings.generations`` generations; the state is saved after each one.

    The candidates are evaluated on ``executor`` (an :class:`~immunav.framework.batch.Executor`: it is used
    and left open), or, when none is given, on this machine's worker processes (``make_executor()``, made
    before any file is written and closed at the end). The keywords ``backend``, ``workers`` and
    ``ray_address`` of before are deprecated: they make the executor as ``make_executor`` does.
    """
    unknown = sorted(set(deprecated) - set(_DEPRECATED_EXECUTOR_KEYWORDS))
    if unknown:
        raise TypeError(f"train() got unexpected keyword argument(s) {', '.join(unknown)}")
    path = Path(state_path)
    state = _resumed_state(path, settings) if resume else _new_state(path, settings)
    own = executor is None
    ex = _executor_of(deprecated) if executor is None else executor
    try:
        if not resume:
            _save(path, state)
        _search(settings, state, path, ex, on_generation)
    except BaseException:  # an error or a signal: stop the workers now, the state on disk is whole
        if own:
            ex.terminate()
        raise
    if own:
        ex.close()
    start = Mapping.from_dict(state["start"], "start")
    final = state["final"]
    best = Mapping.from_dict(decode(final["vector"], start, settings.optimise).to_dict(), "best")
    return TrainResult(
        best,
        start,
        final["scores"][final["pick"]],
        final["scores"]["start"],
        state["history"],
        settings.generations * settings.popsize,
        settings,
    )


def _executor_of(deprecated: dict[str, Any]) -> Executor:
    for name in deprecated:
        if name not in _warned:
            _warned.add(name)
            warnings.warn(
                f"train({name}=...) is deprecated: pass executor=make_executor(backend, workers, ray_address=...)",
                DeprecationWarning,
                stacklevel=3,
            )
    return make_executor(
        deprecated.get("backend", "process"), deprecated.get("workers"), ray_address=deprecated.get("ray_address")
    )


def _resumed_state(path: Path, settings: TrainSettings) -> dict[str, Any]:
    state = _load(path)
    want = json.loads(json.dumps(settings.to_dict()))  # as JSON holds it (tuples are lists)
    if state["settings"] != want:
        diff = sorted(k for k, v in want.items() if state["settings"].get(k) != v)
        raise TrainError(
            f"the state at {str(path)!r} was made with other settings ({', '.join(diff) or 'unknown keys'}); "
            f"resume with the same options, or start anew with another --out"
        )
    try:
        Mapping.from_dict(state["start"], "start")
    except (MappingError, KeyError, TypeError, ValueError) as exc:
        raise TrainStateError(f"the training state {str(path)!r}: its start mapping is damaged ({exc})") from None
    _check_generations(path, state, settings)
    start = Mapping.from_dict(state["start"], "start")
    x0 = np.clip(encode(start, settings.optimise), settings.lower, settings.upper)
    if not _is_vector(state["x0"], settings.dimensions) or not np.allclose(state["x0"], x0, rtol=0, atol=1e-4):
        raise TrainStateError(
            f"the training state {str(path)!r}: x0 is not the start's {settings.dimensions} values within the bounds"
        )
    state["es"] = _replayed_es(path, state, settings)
    return state


def _new_es(x0: np.ndarray, settings: TrainSettings) -> Any:
    import cma

    options = {
        "popsize": settings.popsize,
        "bounds": [settings.lower, settings.upper],
        "seed": np.nan,
        "randn": _Randn(settings.seed),
        "verbose": -9,
        "tolfun": 0,
        "tolx": 0,
        "tolflatfitness": 10**9,
    }
    return cma.CMAEvolutionStrategy(x0, settings.sigma0, options)


def _new_state(path: Path, settings: TrainSettings) -> dict[str, Any]:
    if path.exists():
        raise TrainError(f"a training state exists at {str(path)!r}: add --resume to go on with it, or remove it")
    behaviours = settings.sim.get("behaviour_set", "primitive")
    start = initial_mapping(settings.init, behaviours, settings.init_seed, (settings.lower, settings.upper))
    start.behaviours = behaviours  # what it will be trained and judged with
    x0 = np.clip(encode(start, settings.optimise), settings.lower, settings.upper)
    return {
        "format": STATE_FORMAT,
        "version": STATE_VERSION,
        "settings": json.loads(json.dumps(settings.to_dict())),
        "start": start.to_dict(),
        "x0": [float(v) for v in x0],  # the search's first mean, exactly (the start's file rounds it)
        "es": _new_es(x0, settings),
        "history": [],
        "generations": [],
        "best": None,
    }


def _search(
    settings: TrainSettings,
    state: dict[str, Any],
    path: Path,
    ex: Any,
    on_generation: Callable[[dict[str, Any]], None] | None,
) -> None:
    """The generations still to run, then the final choice; the state is saved after each step."""
    start = Mapping.from_dict(state["start"], "start")
    es = state["es"]
    while len(state["history"]) < settings.generations:
        g = len(state["history"])
        xs = es.ask()
        seeds = _batch_seeds(settings, g)
        per = len(settings.scenarios) * len(seeds)
        items = [
            it for x in xs for it in _items(decode(x, start, settings.optimise), settings, settings.scenarios, seeds)
        ]
        results = _run_all(ex, items)
        fits = [_mean_fitness(results[k * per : (k + 1) * per]) for k in range(len(xs))]
        es.tell(xs, [-f for f in fits])
        state["generations"].append({"x": [[float(v) for v in x] for x in xs], "f": [float(f) for f in fits]})
        k = int(np.argmax(fits))
        if state["best"] is None or fits[k] > state["best"]["fitness"]:
            state["best"] = {"vector": [float(v) for v in xs[k]], "fitness": fits[k], "generation": g}
        row = {
            "generation": g,
            "evaluations": (g + 1) * settings.popsize,
            "best": fits[k],
            "mean": statistics.fmean(fits),
            "best_so_far": state["best"]["fitness"],
            "sigma": float(es.sigma),
            "seeds": seeds,
        }
        state["history"].append(row)
        _save(path, state)
        if on_generation is not None:
            on_generation(row)
    if "final" in state:
        return
    # The final choice, on the same pool seeds for all three: the starting mapping (kept on a tie: a search that
    # found nothing better changes nothing), the best candidate seen, the search's final mean.
    candidates = {
        "start": encode(start, settings.optimise),
        "best seen": np.array(state["best"]["vector"]),
        "final mean": np.clip(es.mean, settings.lower, settings.upper),
    }
    pool = settings.seeds[: settings.select] if settings.select else settings.seeds
    scored = {}
    for name, x in candidates.items():
        m = start if name == "start" else decode(x, start, settings.optimise)
        m = Mapping.from_dict(m.to_dict(), name)  # exactly what the written file will hold
        scored[name] = _mean_fitness(_run_all(ex, _items(m, settings, settings.scenarios, pool)))
    pick = max(candidates, key=lambda n: scored[n])  # the first of equals: the start wins a tie
    state["final"] = {"pick": pick, "scores": scored, "vector": [float(v) for v in candidates[pick]]}
    _save(path, state)


def check_settings_against(settings: TrainSettings) -> None:
    """Fail early (before any file is written) on a start that cannot be built or a bad arbiter option."""
    behaviours = settings.sim.get("behaviour_set", "primitive")
    initial_mapping(settings.init, behaviours, settings.init_seed, (settings.lower, settings.upper))
    if "mapping" in settings.arbiter_options:
        raise TrainError("the candidates are the mappings: give the start with --init, not --arbiter-opt mapping=")
    try:
        cfg = make_config(IdiotypicConfig, {**settings.arbiter_options, "learn": False}, owner="arbiter idiotypic")
    except ConfigError as exc:
        raise TrainError(str(exc)) from None
    if not cfg.idiotope and settings.optimise != "paratope":
        raise TrainError(
            f"--optimise {settings.optimise} changes idiotope affinities that idiotope=false switches "
            f"off; optimise the paratope"
        )
