"""The seven-model table's harness: the issue's bounds, the markdown, the stage cache."""

import json

from evaluation.quad_table import checks, counts_table, quality_table, timed


def summary(**kw) -> dict:
    s = {
        "quads": 3000,
        "sj_min": 0.3,
        "sj_p1": 0.7,
        "sj_mean": 0.96,
        "max_angle_max": 150.0,
        "aspect_mean": 1.2,
        "inverted": 0,
        "rms": 0.001,
        "hausdorff": 0.01,
    }
    return s | kw


def test_checks_are_the_issue_bounds():
    qf = summary()
    assert all(checks(summary(), qf).values())
    # each bound fails on its own just past its limit
    cases = {
        "count": {"quads": 3070},
        "sj_min": {"sj_min": 0.29},
        "sj_p1": {"sj_p1": 0.69},
        "sj_mean": {"sj_mean": 0.959},
        "max_angle": {"max_angle_max": 150.1},
        "no_inverted": {"inverted": 1},
        "aspect": {"aspect_mean": 1.26},
        "rms": {"rms": 0.00121},
    }
    for key, change in cases.items():
        c = checks(summary(**change), qf)
        assert [k for k, ok in c.items() if not ok] == [key]
    assert checks(summary(quads=3059, aspect_mean=1.149, rms=0.0012), qf)["aspect"] is False
    assert all(checks(summary(quads=3060, aspect_mean=1.151, rms=0.0012), qf).values())


def test_quality_table_bolds_the_best_per_column():
    r = {
        "model": "m",
        "summaries": {
            "ours": summary(sj_min=0.5, max_angle_max=140.0, aspect_mean=1.3),
            "QuadriFlow (2%)": summary(sj_min=-0.1, inverted=2, aspect_mean=1.1),
        },
    }
    ours, qf = quality_table([r]).splitlines()[2:]
    assert "| **0.500** |" in ours and "| -0.100 |" in qf
    assert "| **140.0** |" in ours and "| 150.0 |" in qf
    assert "| 1.30 |" in ours and "| **1.10** |" in qf
    assert "| **0** |" in ours and "| 2 |" in qf
    assert "| 3,000 |" in ours  # the count is not a contest


def test_counts_table_marks_misses_and_lists_the_notice():
    r = {
        "model": "m",
        "counts": {
            "1500": {"quads": 1490, "within": True, "notice": []},
            "3000": {"quads": 2640, "within": False, "notice": ["nearest counts 2640 and 3730"]},
        },
    }
    text = counts_table([r])
    assert "| m | 1,490 | **2,640** |" in text
    assert "- m, 3,000: nearest counts 2640 and 3730" in text


def test_timed_makes_once_and_reads_the_time_back(tmp_path):
    product, cpu = tmp_path / "p.txt", tmp_path / "p.cpu.json"
    made = []

    def make():
        made.append(1)
        product.write_text("x")

    first = timed(cpu, product, make)
    assert set(first) == {"user", "system", "wall"} and first["wall"] >= 0
    assert timed(cpu, product, make) == json.loads(cpu.read_text()) == first
    assert made == [1]
    cpu.unlink()
    assert timed(cpu, product, make) is None and made == [1]
