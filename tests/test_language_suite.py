"""The language suite: queries that are not the catalogue's strings, distractors in view, absent objects absent."""

import pytest

from hero.errors import InvalidInputError
from hero.sim.language_suite import (
    ABSENT_HELD_OUT,
    ABSENT_QUERIES,
    LANGUAGE_SCENES,
    language_scene_names,
    make_language_setup,
    normalise,
    stored_strings,
)
from hero.sim.objects import OBJECTS


def test_no_query_is_a_stored_string_of_the_catalogue():
    stored = stored_strings()
    assert normalise("The  Coke can") == normalise("coke can") and normalise("coke can") in stored
    queries = [q for s in LANGUAGE_SCENES for q in (*s.queries, *s.held_out, s.absent[0])]
    queries += list(ABSENT_QUERIES + ABSENT_HELD_OUT)
    assert not [q for q in queries if normalise(q) in stored]


def test_every_catalogue_object_is_asked_for_in_several_ways_among_distractors():
    assert sorted(s.target for s in LANGUAGE_SCENES) == sorted(o.name for o in OBJECTS)
    for s in LANGUAGE_SCENES:
        assert len(s.queries) >= 3 and s.held_out and len(set(s.queries + s.held_out)) == len(s.queries + s.held_out)
        assert len(s.distractors) >= 2 and s.target not in s.distractors
        assert s.absent[1] not in (s.target, *s.distractors)  # what the absent query names is not on the table


def test_setups_place_the_target_and_distractors_from_the_seed():
    name = language_scene_names()[0]
    a, b, c = make_language_setup(name, 4), make_language_setup(name, 4), make_language_setup(name, 5)
    assert a.describe() == b.describe() and a.describe() != c.describe()
    scene = LANGUAGE_SCENES[0]
    assert {p.name for p in a.placements} == {scene.target, *scene.distractors}
    assert a.target == scene.target and a.query == scene.queries[0] and a.name == name
    assert make_language_setup(name, 4, "a banana").query == "a banana"
    for p in a.placements:  # on the table top, inside its edges
        t = a.table
        assert p.z == t.height and t.edge_x < p.x < t.edge_x + t.depth and abs(p.y) < t.width / 2
    with pytest.raises(InvalidInputError, match="unknown language scene"):
        make_language_setup("lang_moon", 0)
