"""`hero bench dds`: the link measurement against its echo process, and the report's verdicts."""

import pytest

from hero.bench.dds import DdsBenchConfig, report_markdown, run_link, targets
from hero.deploy.dds import DdsConfig
from hero.errors import InvalidInputError


@pytest.mark.slow
def test_link_against_the_echo_loses_nothing():
    from _dds_server import private_domain

    res = run_link(DdsConfig(domain=private_domain(), interface="lo"), seconds=1.5)
    assert res["writes"] > 100
    assert res["lost"] == 0 and res["echo"]["crc_bad"] == 0
    assert res["round_trip_ms"]["n"] > 50


def _res(rtt, jitter, lost, diff, caught):
    return {
        "command": "hero bench dds",
        "domain": 5,
        "interface": "lo",
        "quick": True,
        "machine": {
            "cpus": 2,
            "platform": "x",
            "python": "3.11",
            "load_average_start": [1.0],
            "load_average_end": [1.0],
        },
        "link": {
            "round_trip_ms": {"n": 10, "median": 0.4, "p99": rtt, "max": rtt},
            "jitter_ms": {"n": 10, "median": 0.1, "p99": jitter, "max": jitter},
            "period_ms": {"n": 10, "median": 2.0, "p99": 2.1, "max": 2.2},
            "lost": lost,
            "seconds": 1,
            "writes": 500,
            "rate_hz": 500.0,
            "publisher_overruns": 0,
            "echo": {},
            "trips": [],
        },
        "lockstep": {"step_round_trip_ms": {"n": 0}},
        "reach": {
            "final_palm_difference_cm": diff,
            "max_palm_difference_cm": diff,
            "target": [0.4, -0.2, 0.85],
            "seconds": 4.0,
            "steps": 200,
            "dds": {"translation_error_cm": 1.0},
            "in_process": {"translation_error_cm": 1.0},
        },
        "faults": {"caught_fraction": caught, "by_fault": {}},
    }


def test_verdicts():
    good = targets(_res(1.5, 0.3, 0, 0.01, 1.0))
    assert all(v["met"] for v in good.values())
    bad = targets(_res(2.5, 0.6, 1, 0.3, 0.98))
    assert not any(v["met"] for v in bad.values())
    res = _res(2.5, 0.3, 0, 0.01, 1.0)
    res["targets"] = targets(res)
    md = report_markdown(res)
    assert "| LowCmd → LowState round trip p99 (ms) | 2.5 | ≤ 2.0 | **no** |" in md


def test_config_validation():
    with pytest.raises(InvalidInputError, match="minutes"):
        DdsBenchConfig(minutes=0)
    with pytest.raises(InvalidInputError, match="fault repeats"):
        DdsBenchConfig(fault_repeats=-1)
