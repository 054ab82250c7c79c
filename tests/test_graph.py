"""The antibody network as a networkx DiGraph: signs, analysis, export, and ``immunav graph``."""

from __future__ import annotations

import json

import networkx as nx
import numpy as np
import pytest

from immunav.framework.analysis.graph import (
    analyse,
    build_graph,
    components,
    cycles,
    export_graph,
    strengths,
    strongest,
)
from immunav.framework.cli import main


@pytest.fixture
def G():
    P = np.array([[1.0, 0.0], [0.0, -2.0], [0.5, 0.0]])
    M = np.zeros((3, 3))
    M[1, 0] = 0.4  # a recognises b: a stimulated by b (+0.4), b suppressed by a (-k1 * 0.4)
    M[2, 1] = 0.3  # b recognises c
    M[0, 2] = 0.2  # c recognises a
    return build_graph(P, M, ["a", "b", "c"], ["x", "y"], k1=1.5)


def test_edges_are_signed_and_weighted(G):
    assert G.nodes["x"]["kind"] == "antigen" and G.nodes["a"]["kind"] == "antibody"
    assert G["x"]["a"]["weight"] == 1.0 and G["y"]["b"]["weight"] == -2.0 and G["y"]["b"]["sign"] == -1
    assert G["b"]["a"]["weight"] == pytest.approx(0.4) and G["b"]["a"]["kind"] == "idiotope"
    assert G["a"]["b"]["weight"] == pytest.approx(-1.5 * 0.4)


def test_analysis(G):
    s = strongest(G, 2)
    assert s["stimulators"][0] == ("x", "a", 1.0) and s["suppressors"][0] == ("y", "b", -2.0)
    st = strengths(G)
    assert st["a"]["in_stim"] == pytest.approx(1.0 + 0.4) and st["a"]["out_sup"] == pytest.approx(-0.6)
    assert ["a", "b"] in [sorted(c) for c in cycles(G) if len(c) == 2]
    assert components(G) == [["a", "b", "c"]]
    a = analyse(G)
    json.dumps(a)  # plain data
    assert a["edges_by_kind"] == {"paratope": 3, "idiotope": 6}
    assert set(a["centrality"]["a"]) == {"in_degree", "out_degree", "betweenness"}


@pytest.mark.parametrize("suffix, reader", [(".graphml", nx.read_graphml), (".gexf", nx.read_gexf)])
def test_export_round_trips(G, tmp_path, suffix, reader):
    path = export_graph(G, tmp_path / f"n{suffix}")
    back = reader(path)
    assert set(back.nodes) == set(G.nodes) and back.number_of_edges() == G.number_of_edges()
    assert float(back["y"]["b"]["weight"]) == -2.0
    with pytest.raises(ValueError, match=r"graphml or \.gexf"):
        export_graph(G, tmp_path / "n.txt")


def test_graph_command_default_and_saved_mapping(tmp_path, capsys):
    out = tmp_path / "net.graphml"
    assert main(["graph", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "strongest stimulators" in text and "stuck -> reverse" in text
    G = nx.read_graphml(out)
    assert G.number_of_nodes() == 21 and float(G["stuck"]["reverse"]["weight"]) == 6.0
    from immunav.agents.idiotypic import default_mapping

    m = default_mapping()
    m.paratope[0, 7] = 3.0
    m.save(tmp_path / "m.json")
    assert main(["graph", "--mapping", str(tmp_path / "m.json"), "--out", str(tmp_path / "n.gexf"), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["strongest"]["stimulators"][0] == ["stuck", "reverse", 3.0]  # the saved mapping's, not 6.0
    assert main(["graph", "--out", str(tmp_path / "n.png")]) == 2
