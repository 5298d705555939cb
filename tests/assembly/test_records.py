"""Assembly results survive a JSON round trip (the task cache stores them as data)."""

from __future__ import annotations

import json

import numpy as np
from assemblykit import occa_assembly

from occa_build.assembly import records


def test_round_trip_through_json():
    kit, grouping, p, sus = occa_assembly()
    g2 = records.grouping_from(json.loads(json.dumps(records.grouping_data(grouping))))
    assert np.array_equal(g2.strip_group, grouping.strip_group)
    assert g2.groups == grouping.groups and g2.cut_rivets == grouping.cut_rivets
    assert records.plan_from(json.loads(json.dumps(records.plan_data(p)))) == p
    assert records.suspension_from(json.loads(json.dumps(records.suspension_data(sus)))) == sus
    rep = records.summary(kit, grouping, p, sus)
    assert sum(x["rivets"] for x in rep["groups"]) + rep["join_rivets"] == kit.n_rivets
    assert len(rep["hanging_points"]) == 4
