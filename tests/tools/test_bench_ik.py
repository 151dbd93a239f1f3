"""resolver bench ik: a smoke run on a few pairs (timings are never asserted)."""

from __future__ import annotations

import argparse

import pytest

pytest.importorskip("ssik")

from resolver.tools import bench_ik


def test_suite_rows_and_the_distance_claim():
    rows = bench_ik.suite(count=4, seed=3)
    assert rows[0].measure.startswith("nearest − ssik")
    assert len(rows) == 4
    # The exact search is never farther from the seed than ssik's sampled answer.
    assert rows[0].value <= bench_ik.ROUND_OFF


def test_run_prints_the_table(capsys):
    parser = argparse.ArgumentParser()
    bench_ik.add_arguments(parser)
    assert bench_ik.run(parser.parse_args(["--pairs", "3"])) == 0
    assert "ik_nearest_batch per pose" in capsys.readouterr().out
    with pytest.raises(ValueError, match="--pairs"):
        bench_ik.run(parser.parse_args(["--pairs", "1"]))
