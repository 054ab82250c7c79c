"""Registries: entry-point loading from fake distributions (as pluggy's testing/test_pluginmanager.py does),
lazy import, versioned ids, and errors that name the plugin, its distribution and the reason."""

from __future__ import annotations

import importlib.metadata as md
import sys
import textwrap

import pytest

from immunav.framework import Arbiter, PluginError, Registry, Scenario, arbiters, scenarios
from immunav.framework.plugins.registry import ARBITER_GROUP, SCENARIO_GROUP

GROUP = "immunav.arbiters"


class FakeDistribution(md.Distribution):
    """An installed distribution that exists only in memory: METADATA and entry_points.txt."""

    def __init__(self, name: str, entry_points: dict[str, str], version: str = "1.2.3", group: str = GROUP) -> None:
        self._files = {
            "METADATA": f"Metadata-Version: 2.1\nName: {name}\nVersion: {version}\n",
            "entry_points.txt": f"[{group}]\n" + "".join(f"{k} = {v}\n" for k, v in entry_points.items()),
        }

    def read_text(self, filename: str) -> str | None:
        return self._files.get(filename)

    def locate_file(self, path):  # pragma: no cover - not needed for entry points
        raise FileNotFoundError(path)


def eps(*dists: FakeDistribution, group: str = GROUP) -> list[md.EntryPoint]:
    return [ep for d in dists for ep in d.entry_points.select(group=group)]


@pytest.fixture(scope="module", autouse=True)
def plugin_modules(tmp_path_factory):
    """Importable modules behind the fake entry points."""
    root = tmp_path_factory.mktemp("fake_plugins")
    (root / "fakeplug_good.py").write_text(
        textwrap.dedent('''
        from dataclasses import dataclass
        from immunav.framework import Arbiter

        @dataclass(frozen=True)
        class GoodConfig:
            gain: float = 1.0
            name: str = "x"
            flag: bool = False

        class Good(Arbiter):
            """Always goes forward."""
            Config = GoodConfig
            description = "a good fake arbiter"
            def decide(self, obs):
                return 3

        class GoodV2(Good):
            version = 2
            description = "version two"
    ''')
    )
    (root / "fakeplug_lazy.py").write_text(
        textwrap.dedent("""
        from immunav.framework import Arbiter
        class Lazy(Arbiter):
            description = "imported only when asked for"
            def decide(self, obs):
                return 7
    """)
    )
    (root / "fakeplug_broken.py").write_text("import this_module_does_not_exist_anywhere\n")
    (root / "fakeplug_wrong.py").write_text(
        textwrap.dedent("""
        class NotAnArbiter:
            pass

        from immunav.framework import Arbiter
        class Abstract(Arbiter):
            description = "forgot decide"

        class BadConfig(Arbiter):
            description = "mutable config"
            class Config:
                pass
            def decide(self, obs):
                return 0
    """)
    )
    sys.path.insert(0, str(root))
    yield root
    sys.path.remove(str(root))
    for name in ("fakeplug_good", "fakeplug_lazy", "fakeplug_broken", "fakeplug_wrong"):
        sys.modules.pop(name, None)


def make(*dists: FakeDistribution) -> Registry:
    return Registry("arbiter", Arbiter, GROUP, entry_points=eps(*dists))


def test_fake_distribution_plugin_loads_with_its_origin():
    reg = make(FakeDistribution("acme-robots", {"good-v0": "fakeplug_good:Good"}))
    assert reg.ids() == ["good-v0"]
    cls = reg.get("good-v0")
    assert cls.__name__ == "Good" and issubclass(cls, Arbiter)
    [info] = reg.infos()
    assert (info.id, info.origin, info.description, info.error, info.version) == (
        "good-v0",
        "acme-robots 1.2.3",
        "a good fake arbiter",
        None,
        0,
    )


def test_entry_points_are_imported_lazily_on_first_lookup():
    sys.modules.pop("fakeplug_lazy", None)
    reg = make(FakeDistribution("lazy-dist", {"lazy-v0": "fakeplug_lazy:Lazy"}))
    assert "lazy-v0" in reg.ids()
    assert "fakeplug_lazy" not in sys.modules, "listing ids must not import the plugin"
    assert reg.get("lazy").__name__ == "Lazy"
    assert "fakeplug_lazy" in sys.modules


def test_bare_name_means_highest_version():
    reg = make(FakeDistribution("d", {"good-v0": "fakeplug_good:Good", "good-v2": "fakeplug_good:GoodV2"}))
    assert reg.resolve("good") == "good-v2"
    assert reg.get("good").version == 2
    assert reg.get("good-v0").version == 0


@pytest.mark.parametrize(
    "value, reason",
    [
        ("fakeplug_broken:Anything", "ModuleNotFoundError: No module named 'this_module_does_not_exist_anywhere'"),
        ("fakeplug_good:Missing", "AttributeError"),
        ("fakeplug_wrong:NotAnArbiter", "is not a subclass of immunav.framework.plugins.arbiter.Arbiter"),
        ("fakeplug_wrong:Abstract", "does not implement decide"),
        ("fakeplug_wrong:BadConfig", "Config must be a frozen dataclass"),
    ],
    ids=["import-error", "missing-attribute", "not-an-arbiter", "abstract", "mutable-config"],
)
def test_a_broken_plugin_names_itself_its_distribution_and_the_reason_and_spares_the_others(value, reason):
    reg = make(
        FakeDistribution("good-dist", {"good-v0": "fakeplug_good:Good"}),
        FakeDistribution("broken-dist", {"broken-v0": value}, version="0.9"),
    )
    with pytest.raises(PluginError) as exc:
        reg.get("broken-v0")
    msg = str(exc.value)
    assert "'broken-v0'" in msg and "broken-dist 0.9" in msg and reason in msg
    # the error is remembered, by full id and by bare name, and the good plugin still works
    with pytest.raises(PluginError, match="broken-dist"):
        reg.get("broken")
    assert reg.get("good").__name__ == "Good"
    infos = {i.id: i for i in reg.infos()}
    assert infos["good-v0"].error is None
    assert reason in infos["broken-v0"].error and infos["broken-v0"].origin == "broken-dist 0.9"
    assert [e.id for e in reg.errors()] == ["broken-v0"]


def test_infos_lists_failures_without_raising():
    reg = make(
        FakeDistribution("good-dist", {"good-v0": "fakeplug_good:Good"}),
        FakeDistribution("broken-dist", {"broken-v0": "fakeplug_broken:X"}),
    )
    infos = reg.infos()
    assert [(i.id, i.error is None) for i in infos] == [("good-v0", True), ("broken-v0", False)]


def test_duplicate_id_from_two_distributions_keeps_the_first_and_records_the_second():
    reg = make(
        FakeDistribution("first-dist", {"good-v0": "fakeplug_good:Good"}),
        FakeDistribution("second-dist", {"good-v0": "fakeplug_lazy:Lazy"}),
    )
    assert reg.get("good-v0").__name__ == "Good"
    [err] = reg.errors()
    assert "duplicate arbiter id 'good-v0'" in err.error
    assert "first-dist 1.2.3" in err.error and "second-dist 1.2.3" in err.error


def test_the_same_distribution_seen_twice_is_not_a_duplicate():
    d = FakeDistribution("twice", {"good-v0": "fakeplug_good:Good"})
    reg = Registry("arbiter", Arbiter, GROUP, entry_points=eps(d) + eps(d))
    assert reg.ids() == ["good-v0"] and reg.errors() == []


def test_malformed_id_is_recorded_with_its_distribution():
    reg = make(FakeDistribution("sloppy", {"NoVersion": "fakeplug_good:Good", "good-v0": "fakeplug_good:Good"}))
    assert reg.ids() == ["good-v0"]
    [err] = reg.errors()
    assert "sloppy" in err.error and "'NoVersion'" in err.error and "name-v0" in err.error
    assert err.version is None


def test_unknown_name_lists_the_known_ones():
    reg = make(FakeDistribution("d", {"good-v0": "fakeplug_good:Good"}))
    with pytest.raises(PluginError, match=r"unknown arbiter 'nope'; known: good-v0"):
        reg.get("nope")
    assert "nope" not in reg and "good" in reg


def test_register_in_code_rejects_duplicates_and_non_arbiters():
    reg = Registry("arbiter", Arbiter)  # no entry points at all: a fresh, empty registry
    import fakeplug_good

    reg.register("good-v0", fakeplug_good.Good)
    with pytest.raises(PluginError, match=r"arbiter 'good-v0' from code is already registered by code"):
        reg.register("good-v0", fakeplug_good.Good)
    with pytest.raises(PluginError, match=r"'plain-v0' from code: .*not a subclass"):
        reg.register("plain-v0", dict)
    with pytest.raises(PluginError, match=r"must look like 'name-v0'"):
        reg.register("Bad Name", fakeplug_good.Good)
    assert reg.ids() == ["good-v0"]


def test_create_builds_the_config_from_options():
    reg = make(FakeDistribution("d", {"good-v0": "fakeplug_good:Good"}))
    arb = reg.create("good", {"gain": "2.5", "flag": "yes"})
    assert arb.config.gain == 2.5 and arb.config.flag is True


def test_registries_are_independent_objects():
    a = make(FakeDistribution("d", {"good-v0": "fakeplug_good:Good"}))
    b = Registry("arbiter", Arbiter)
    assert a.ids() == ["good-v0"] and b.ids() == []


def test_scenario_registry_rejects_an_arbiter():
    d = FakeDistribution("mixed-up", {"good-v0": "fakeplug_good:Good"}, group=SCENARIO_GROUP)
    reg = Registry("scenario", Scenario, SCENARIO_GROUP, entry_points=eps(d, group=SCENARIO_GROUP))
    with pytest.raises(
        PluginError,
        match=r"scenario 'good-v0' from mixed-up 1.2.3: .* not a subclass of "
        r"immunav.framework.plugins.scenario.Scenario",
    ):
        reg.get("good-v0")


def test_built_ins_come_through_the_same_entry_points():
    arb_eps = {ep.name: ep for ep in md.entry_points(group=ARBITER_GROUP)}
    scen_eps = {ep.name: ep for ep in md.entry_points(group=SCENARIO_GROUP)}
    for name in ("random-v0", "subsumption-v0"):
        assert name in arb_eps and arb_eps[name].dist.metadata["Name"] == "immunav"
    for name in ("one-door-v0", "two-door-v0", "cluttered-v0", "two-room-v0", "arena-v0"):
        assert name in scen_eps and scen_eps[name].dist.metadata["Name"] == "immunav"
    infos = {i.id: i for i in arbiters().infos() + scenarios().infos()}
    for name in ("random-v0", "subsumption-v0", "one-door-v0", "arena-v0"):
        assert infos[name].origin == "built in" and infos[name].error is None and infos[name].description


def test_importing_the_package_loads_no_plugin():
    import subprocess

    code = (
        "import sys, immunav.framework; "
        "print(any(m.startswith(('immunav.agents.', 'immunav.scenarios.')) for m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-P", "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
