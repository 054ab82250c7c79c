"""The mapping file format: the shipped default, round trips, and errors that name the problem."""

from __future__ import annotations

import json

import numpy as np
import pytest

from immunav.agents.idiotypic import ANTIBODY_NAMES, Mapping, MappingError, default_mapping


def test_default_ships_as_package_data_and_every_entry_is_explained():
    m = default_mapping()
    assert m.paratope.shape == (12, 9) and m.idiotope.shape == (12, 12)
    assert np.count_nonzero(m.idiotope) >= 5
    for i, name in enumerate(ANTIBODY_NAMES):
        if m.paratope[i].any():
            assert m.paratope_why.get(name), f"paratope row {name} has no reason"
    assert len(m.idiotope_why) == np.count_nonzero(m.idiotope)


def test_round_trip_through_a_file(tmp_path):
    m = default_mapping()
    m.paratope[3, 0] = 0.123
    path = tmp_path / "m.json"
    m.save(path)
    back = Mapping.load(path)
    np.testing.assert_allclose(back.paratope, m.paratope)
    np.testing.assert_allclose(back.idiotope, m.idiotope)
    assert back.idiotope_why == m.idiotope_why
    data = json.loads(path.read_text())  # human-editable: names, not indices
    assert data["paratope"]["forward"]["open_space"] == 0.123


@pytest.mark.parametrize(
    "patch, message",
    [
        ({"paratope": {"fly": {"stuck": 1}}}, "unknown antibody 'fly'"),
        ({"paratope": {"reverse": {"rain": 1}}}, "unknown antigen 'rain'"),
        ({"paratope": {"reverse": {"stuck": "high"}}}, "finite number"),
        ({"idiotope": [{"recogniser": "reverse", "recognised": "search"}]}, "needs"),
        (
            {
                "idiotope": [
                    {"recogniser": "reverse", "recognised": "search", "affinity": 1},
                    {"recogniser": "reverse", "recognised": "search", "affinity": 2},
                ]
            },
            "twice",
        ),
        ({"format": "other"}, "'format' must be"),
        ({"colour": "red"}, "unknown key"),
    ],
)
def test_malformed_files_are_rejected_with_the_reason(tmp_path, patch, message):
    data = default_mapping().to_dict()
    data.update(patch)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    with pytest.raises(MappingError, match=message):
        Mapping.load(path)


def test_ablation_keeps_paratope_and_drops_idiotope():
    m = default_mapping()
    a = m.without_idiotope()
    assert not a.idiotope.any() and np.array_equal(a.paratope, m.paratope)
