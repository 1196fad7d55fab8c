"""``sct-drake crossings``: the randomized draws, and the resume from its output file
(a fake run per crossing: no simulation here)."""

import json

import pytest

from sct_drake.experiments.beyond import crossings


def fake_run(calls):
    def run(draw, *, recheck, time_limit=40.0):
        calls.append((draw["trial"], recheck))
        return draw | {
            "recheck": recheck,
            "collision": not recheck,
            "success": True,
            "first_contact_s": None if recheck else 2.0,
            "completed_after_s": 8.0,
            "pauses": int(recheck),
            "paused_s": 6.0 if recheck else 0.0,
            "wall_time_s": 0.0,
        }

    return run


def test_the_draws_stay_in_their_ranges_and_the_forearm_reaches_the_path_when_drawn():
    for draw in crossings.crossing_draws(50, 3):
        assert crossings.ARRIVE_S[0] <= draw["arrive_s"] <= crossings.ARRIVE_S[1]
        assert crossings.HEIGHT_M[0] <= draw["z"] <= crossings.HEIGHT_M[1] and crossings.SPEED_M_S[0] <= draw["speed"] <= crossings.SPEED_M_S[1]
        tip = draw["y_start"] + crossings.TIP_M + draw["speed"] * draw["arrive_s"]
        assert tip == pytest.approx(crossings.PATH_Y)
    assert crossings.crossing_draws(5, 3) == crossings.crossing_draws(5, 3)


def test_an_interrupted_comparison_resumes_from_its_output_file(tmp_path, monkeypatch, capsys):
    out = tmp_path / "rows.jsonl"
    calls = []
    monkeypatch.setattr(crossings, "run_crossing", fake_run(calls))
    first = fake_run([])(crossings.crossing_draws(3, 0)[0], recheck=True)
    out.write_text(json.dumps(first) + "\n" + '{"trial": 0, "arr')  # interrupted while writing the second row
    assert crossings.main(["--trials", "3", "--out", str(out), "--json"]) == 0
    assert calls == [(0, False), (1, True), (1, False), (2, True), (2, False)]
    rows = [json.loads(line) for line in out.read_text().splitlines()]
    assert sorted((r["trial"], r["recheck"]) for r in rows) == sorted([(k, flag) for k in range(3) for flag in (True, False)])
    result = json.loads(capsys.readouterr().out)
    assert result["recheck"]["trials"] == 3 and result["recheck"]["collisions"] == 0 and result["no_recheck"]["collisions"] == 3
    calls.clear()
    assert crossings.main(["--trials", "3", "--out", str(out), "--json"]) == 0  # all done: nothing runs again
    assert calls == []


def test_a_file_of_another_seed_is_refused_in_one_line(tmp_path, monkeypatch, capsys):
    out = tmp_path / "rows.jsonl"
    out.write_text(json.dumps(fake_run([])(crossings.crossing_draws(1, 7)[0], recheck=True)) + "\n")
    monkeypatch.setattr(crossings, "run_crossing", fake_run([]))
    with pytest.raises(SystemExit) as exit_info:
        crossings.main(["--trials", "2", "--seed", "0", "--out", str(out)])
    assert exit_info.value.code == 2
    assert "trial 0 is another draw (another seed?)" in capsys.readouterr().err
