"""A language suite: queries that are not the catalogue's strings, for every object, with distractors in view, and
queries for objects that are not there.

Each :class:`LanguageScene` puts one catalogue object (the target) on the standard table among two distractors —
at least one of them a thing the query must be read to tell apart (another can, another fruit, another bottle) — and
names the target with paraphrases, attributes and uses ("the soda can", "the green fruit", "something to boil water
in"). ``queries`` were the ones the embedded matcher was designed on; ``held_out`` were written beside them and
only reported. Absent queries name things that are not in the scene — everyday objects outside the catalogue and
catalogue objects left off the table — and must be refused. No query equals a catalogue object's query string or
description (tests/test_language_suite.py). Placement is the grasp scenes' (``grasp_scenes.place_objects``), drawn
from the seed.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass

import numpy as np

from hero.errors import InvalidInputError
from hero.sim.grasp_scenes import TABLE_STANDARD, GraspSetup, place_objects
from hero.sim.objects import OBJECTS_BY_NAME, get_object

PREFIX = "lang_"
SPREAD = 0.40  # m: distractors within this of the target (as the testing scenes; a helicopter spans 39 cm)


@dataclass(frozen=True)
class LanguageScene:
    target: str
    distractors: tuple[str, ...]
    queries: tuple[str, ...]  # paraphrase, attribute and use queries (designed on)
    held_out: tuple[str, ...]  # reported only
    absent: tuple[str, str]  # (query, name) of a catalogue object that is not on this table

    def __post_init__(self) -> None:
        for n in (self.target, *self.distractors, self.absent[1]):
            get_object(n)
        if self.absent[1] in (self.target, *self.distractors):
            raise InvalidInputError(f"{self.absent[1]!r} is on the table of {self.name!r}: it is not absent")

    @property
    def name(self) -> str:
        return PREFIX + self.target


LANGUAGE_SCENES: tuple[LanguageScene, ...] = (
    LanguageScene(
        "coke_can",
        ("black_can", "orange"),
        ("the red soda can", "a can of cola", "the red drink can"),
        ("a Coke",),
        ("a kettle for tea", "kettle"),
    ),
    LanguageScene(
        "red_apple",
        ("green_apple", "orange"),
        ("the red fruit", "an apple that is red", "a shiny red apple"),
        ("the ripe red apple",),
        ("the plush dog", "toy_dog"),
    ),
    LanguageScene(
        "green_apple",
        ("red_apple", "orange_cube"),
        ("the green fruit", "an apple that is green", "a light green apple"),
        ("a Granny Smith apple",),
        ("the spray bottle", "cleaner_bottle"),
    ),
    LanguageScene(
        "orange_cube",
        ("orange", "book"),
        ("the wooden block", "a small orange cube", "the toy block"),
        ("the orange block",),
        ("the coffee mug", "orange_mug"),
    ),
    LanguageScene(
        "estop_button",
        ("robot_hand", "spam"),
        ("the big red push button", "the emergency button", "a stop switch"),
        ("the kill switch",),
        ("the olive oil", "olive_oil_bottle"),
    ),
    LanguageScene(
        "robot_hand",
        ("estop_button", "helicopter"),
        ("the robotic hand", "a mechanical hand with fingers", "the grey robot gripper"),
        ("the metal hand",),
        ("the carrot plush", "carrot"),
    ),
    LanguageScene(
        "game_cartridge",
        ("book", "spam"),
        ("the video game case", "a game box", "the red plastic game case"),
        ("the Nintendo game",),
        ("the soda can", "coke_can"),
    ),
    LanguageScene(
        "olive_oil_bottle",
        ("water_bottle", "hand_soap"),
        ("the bottle of olive oil", "the cooking oil", "a tall dark green bottle"),
        ("the oil bottle",),
        ("the lime green apple", "green_apple"),
    ),
    LanguageScene(
        "hand_soap",
        ("cleaner_bottle", "starbucks_coffee"),
        ("the soap dispenser", "the liquid soap bottle", "something to wash my hands with"),
        ("the pump bottle",),
        ("the toy helicopter", "helicopter"),
    ),
    LanguageScene(
        "chip_can",
        ("coke_can", "orange_mug"),
        ("the Pringles", "a tube of potato chips", "the crisps"),
        ("the can of crisps",),
        ("the violet hardcover", "purple_book"),
    ),
    LanguageScene(
        "piranha_plant",
        ("red_apple", "broccoli"),
        ("the plush plant toy", "the red flower toy", "the Mario plant"),
        ("the plant plushie",),
        ("the emergency stop", "estop_button"),
    ),
    LanguageScene(
        "kettle",
        ("water_bottle", "orange_mug"),
        ("the electric kettle", "something to boil water in", "the white kettle"),
        ("the water boiler",),
        ("the video game", "game_cartridge"),
    ),
    LanguageScene(
        "toy_dog",
        ("carrot", "broccoli"),
        ("the stuffed puppy", "the brown dog toy", "a plush dog"),
        ("the puppy toy",),
        ("the big red apple", "red_apple"),
    ),
    LanguageScene(
        "starbucks_coffee",
        ("kettle", "book"),
        ("the coffee cup", "a paper cup of coffee", "the cup with a lid"),
        ("the takeaway coffee",),
        ("the chips", "chip_can"),
    ),
    LanguageScene(
        "orange_mug",
        ("orange", "cleaner_bottle"),
        ("the orange cup", "a ceramic mug", "something to drink coffee from"),
        ("the mug",),
        ("the robotic gripper", "robot_hand"),
    ),
    LanguageScene(
        "water_bottle",
        ("olive_oil_bottle", "black_can"),
        ("the blue bottle", "a metal drinking bottle", "something to drink water from"),
        ("the flask",),
        ("the Starbucks cup", "starbucks_coffee"),
    ),
    LanguageScene(
        "purple_book",
        ("book", "orange_mug"),
        ("the violet book", "the purple hardcover", "a purple notebook"),
        ("the purple novel",),
        ("the soap bottle", "hand_soap"),
    ),
    LanguageScene(
        "helicopter",
        ("robot_hand", "toy_dog"),
        ("the toy helicopter", "the yellow aircraft", "a model chopper"),
        ("the little helicopter",),
        ("the black tin can", "black_can"),
    ),
    LanguageScene(
        "spam",
        ("black_can", "game_cartridge"),
        ("the canned meat", "a tin of spam", "the blue and yellow tin"),
        ("the luncheon meat",),
        ("the orange fruit", "orange"),
    ),
    LanguageScene(
        "cleaner_bottle",
        ("hand_soap", "water_bottle"),
        ("the spray bottle", "the cleaning spray", "the green bottle with a trigger"),
        ("the cleaning product",),
        ("the broccoli floret", "broccoli"),
    ),
    LanguageScene(
        "carrot",
        ("orange", "broccoli"),
        ("the plush carrot", "the orange vegetable", "a carrot toy"),
        ("the stuffed carrot",),
        ("the electric kettle", "kettle"),
    ),
    LanguageScene(
        "broccoli",
        ("carrot", "green_apple"),
        ("the broccoli toy", "the green vegetable", "a stuffed broccoli"),
        ("the plush broccoli",),
        ("the orange wooden cube", "orange_cube"),
    ),
    LanguageScene(
        "orange",
        ("red_apple", "orange_cube"),
        ("the citrus fruit", "an orange fruit", "a round orange"),
        ("the tangerine",),
        ("the blue novel", "book"),
    ),
    LanguageScene(
        "book",
        ("purple_book", "game_cartridge"),
        ("the blue book", "a paperback", "the book with a blue cover"),
        ("the blue paperback",),
        ("the cola can", "coke_can"),
    ),
    LanguageScene(
        "black_can",
        ("coke_can", "water_bottle"),
        ("the black drink can", "a dark soda can", "the matte black can"),
        ("the black soda can",),
        ("the Pringles can", "chip_can"),
    ),
)
LANGUAGE_SCENES_BY_NAME: dict[str, LanguageScene] = {s.name: s for s in LANGUAGE_SCENES}

# Everyday things outside the catalogue: refused on every table (designed on / reported only).
ABSENT_QUERIES: tuple[str, ...] = (
    "a banana",
    "a pair of scissors",
    "the laptop",
    "a tennis ball",
    "the stapler",
    "a wine glass",
    "the remote control",
    "a purple elephant",
    "a screwdriver",
    "the teddy bear",
    "a pineapple",
    "a computer mouse",
)
ABSENT_HELD_OUT: tuple[str, ...] = (
    "a hammer",
    "the headphones",
    "a jar of honey",
    "a tube of toothpaste",
    "a rubber duck",
    "the wallet",
)


def language_scene_names() -> tuple[str, ...]:
    return tuple(LANGUAGE_SCENES_BY_NAME)


def language_scene(name: str) -> LanguageScene:
    try:
        return LANGUAGE_SCENES_BY_NAME[name]
    except KeyError:
        raise InvalidInputError(
            f"unknown language scene {name!r}; valid: {', '.join(LANGUAGE_SCENES_BY_NAME)}"
        ) from None


def make_language_setup(name: str, seed: int = 0, query: str | None = None) -> GraspSetup:
    """The scene ``name`` with placement drawn from ``seed``; ``query`` (default its first) is what the robot is
    asked for — one of the scene's queries, or an absent one (then the setup's target is the object on the table the
    query does not name: nothing should be grasped)."""
    s = language_scene(name)
    q = query if query is not None else s.queries[0]
    rng = np.random.default_rng([seed, zlib.crc32(s.name.encode())])
    table, placements = place_objects(rng, TABLE_STANDARD, s.target, s.distractors, SPREAD)
    return GraspSetup(s.name, q, s.target, table, tuple(placements), seed)


def stored_strings() -> set[str]:
    """The catalogue's query strings and descriptions, normalised (lower case, single spaces, no article)."""
    return {normalise(t) for o in OBJECTS_BY_NAME.values() for t in (o.query, o.description)}


def normalise(text: str) -> str:
    words = text.lower().replace(",", " ").split()
    while words and words[0] in ("a", "an", "the"):
        words = words[1:]
    return " ".join(words)
