"""Unitree's motion-switcher RPC: ask which built-in motion controller runs (CheckMode) and release it (ReleaseMode)
so that low-level commands take effect. The client is what the bring-up uses; the service is what the simulator
server answers with.

Service ``motion_switcher``, API version 1.0.0.1; ids CheckMode 1001, SelectMode 1002, ReleaseMode 1003
(unitree_sdk2py ``comm/motion_switcher``). A request's ``identity.id`` is unique (``time.monotonic_ns()``), its
``parameter`` and the response's ``data`` are JSON; status 0 is success, 3203 an API the service does not have.
"""

from __future__ import annotations

import json
import threading
import time

from hero.deploy.dds import MOTION_SWITCHER_SERVICE, DdsConfig, participant, qos_reliable, rpc_topics
from hero.deploy.messages import Request_, RequestHeader_, RequestIdentity_, Response_, ResponseHeader_, ResponseStatus_

API_CHECK_MODE = 1001
API_SELECT_MODE = 1002
API_RELEASE_MODE = 1003
STATUS_OK = 0
STATUS_NOT_IMPLEMENTED = 3203
RESEND_PERIOD = 0.5  # s between repeats of an unanswered request (CheckMode and ReleaseMode are idempotent)


class MotionSwitcherClient:
    """Requests to the robot's motion switcher; a method returns None when no answer came within ``timeout``."""

    def __init__(self, dds: DdsConfig, timeout: float = 2.0):
        from cyclonedds.pub import DataWriter
        from cyclonedds.sub import DataReader
        from cyclonedds.topic import Topic

        dp = participant(dds)
        req, resp = rpc_topics(MOTION_SWITCHER_SERVICE)
        self._writer = DataWriter(dp, Topic(dp, req, Request_), qos=qos_reliable(8))
        self._reader = DataReader(dp, Topic(dp, resp, Response_), qos=qos_reliable(8))
        self.timeout = timeout

    def _call(self, api_id: int, parameter: dict | None = None) -> Response_ | None:
        ident = time.monotonic_ns()
        request = Request_(
            header=RequestHeader_(identity=RequestIdentity_(id=ident, api_id=api_id)),
            parameter=json.dumps(parameter or {}),
        )
        now = time.monotonic()
        end, next_send = now + self.timeout, now
        while time.monotonic() < end:
            # sent once both directions have matched (a response written before the service has discovered this
            # reader is lost), and again every RESEND_PERIOD until an answer comes: discovery takes a moment
            if self._matched() and time.monotonic() >= next_send:
                self._writer.write(request)
                next_send = time.monotonic() + RESEND_PERIOD
            for r in self._reader.take(N=8):
                if isinstance(r, Response_) and r.header.identity.id == ident:
                    return r
            time.sleep(0.01)
        return None

    def _matched(self) -> bool:
        return bool(self._writer.get_matched_subscriptions()) and bool(self._reader.get_matched_publications())

    def check_mode(self) -> dict | None:
        """``{"form": ..., "name": ...}``; an empty name means no built-in controller is active."""
        r = self._call(API_CHECK_MODE)
        if r is None or r.header.status.code != STATUS_OK:
            return None
        try:
            data = json.loads(r.data or "{}")
        except json.JSONDecodeError:
            return None
        return {"form": str(data.get("form", "")), "name": str(data.get("name", ""))}

    def release_mode(self) -> bool:
        r = self._call(API_RELEASE_MODE)
        return r is not None and r.header.status.code == STATUS_OK


class MotionSwitcherService:
    """The service side, for the simulator server: holds the active mode's name ('' when released)."""

    def __init__(self, mode: str = ""):
        self.mode = mode
        self._lock = threading.Lock()

    @property
    def released(self) -> bool:
        return self.mode == ""

    def handle(self, request: Request_) -> Response_:
        api = int(request.header.identity.api_id)
        code, data = STATUS_OK, ""
        with self._lock:
            if api == API_CHECK_MODE:
                data = json.dumps({"form": "0", "name": self.mode})
            elif api == API_RELEASE_MODE:
                self.mode = ""
            elif api == API_SELECT_MODE:
                try:
                    self.mode = str(json.loads(request.parameter or "{}").get("name", ""))
                except json.JSONDecodeError:
                    code = STATUS_NOT_IMPLEMENTED
            else:
                code = STATUS_NOT_IMPLEMENTED
        return Response_(
            header=ResponseHeader_(identity=request.header.identity, status=ResponseStatus_(code=code)), data=data
        )
