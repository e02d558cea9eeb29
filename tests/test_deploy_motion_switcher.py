"""MotionSwitcherClient: a request is sent once both directions have matched and repeated until it is answered."""

from __future__ import annotations

import pytest

pytest.importorskip("cyclonedds")

from hero.deploy.messages import Response_  # noqa: E402
from hero.deploy.motion_switcher import MotionSwitcherClient, MotionSwitcherService  # noqa: E402


class _Link:
    """A writer/reader pair standing in for DDS: the service answers from the ``answer_from``-th request on (earlier
    answers are lost, as when the service has not yet discovered the client's reader)."""

    def __init__(self, answer_from: int, matched_after: int = 0):
        self.service = MotionSwitcherService(mode="ai")
        self.requests = 0
        self.answer_from = answer_from
        self.matched_after = matched_after
        self.polls = 0
        self.inbox: list[Response_] = []

    # writer side
    def write(self, request) -> None:
        self.requests += 1
        if self.requests >= self.answer_from:
            self.inbox.append(self.service.handle(request))

    def get_matched_subscriptions(self) -> list:
        self.polls += 1
        return [1] if self.polls > self.matched_after else []

    # reader side
    def take(self, N: int = 8) -> list:
        out, self.inbox = self.inbox[:N], self.inbox[N:]
        return out

    def get_matched_publications(self) -> list:
        return [1] if self.polls > self.matched_after else []


def _client(link: _Link, timeout: float) -> MotionSwitcherClient:
    client = MotionSwitcherClient.__new__(MotionSwitcherClient)
    client._writer, client._reader, client.timeout = link, link, timeout
    return client


def test_a_lost_answer_is_asked_again():
    link = _Link(answer_from=2)
    assert _client(link, timeout=3.0).check_mode() == {"form": "0", "name": "ai"}
    assert link.requests == 2


def test_nothing_is_sent_before_both_directions_have_matched():
    link = _Link(answer_from=1, matched_after=5)
    assert _client(link, timeout=3.0).release_mode()
    assert link.requests == 1 and link.service.released


def test_no_answer_within_the_timeout_is_none():
    link = _Link(answer_from=10**6)
    assert _client(link, timeout=0.3).check_mode() is None
    assert link.requests == 1  # 0.3 s is within one resend period
