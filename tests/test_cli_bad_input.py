"""Bad scenario files: `triage run` and `triage validate` exit 2 with one message naming file, line and field."""

from __future__ import annotations

import pytest

from mission.cli import main

GOOD = """\
name: t
site:
  bounds: [0, 0, 20, 20]
casualties:
  - name: A
    position: [10, 10]
    tag_id: 4
mission:
  radius_m: 2.5
"""

CASES = {
    "unknown key": (GOOD.replace("    tag_id: 4", "    tag_id: 4\n    colour: red"), 8, "casualties[0].colour", "unknown key"),
    "wrong type": (GOOD.replace("radius_m: 2.5", "radius_m: far"), 9, "mission.radius_m", "expected a number"),
    "negative radius": (GOOD.replace("radius_m: 2.5", "radius_m: -1"), 9, "mission.radius_m", "must be positive"),
    "outside the site": (GOOD.replace("[10, 10]", "[30, 10]"), 6, "casualties[0].position", "outside the site"),
    "duplicate tag": (GOOD.replace("mission:", "  - name: B\n    position: [5, 5]\n    tag_id: 4\nmission:"), 10,
                      "casualties[1].tag_id", "already used"),
    "infinite number": (GOOD.replace("[10, 10]", "[10, .inf]"), 6, "casualties[0].position[1]", "must be finite"),
    "not a number": (GOOD.replace("radius_m: 2.5", "radius_m: .nan"), 9, "mission.radius_m", "must be finite"),
    "integer too large": (GOOD.replace("[10, 10]", "[10, " + "9" * 400 + "]"), 6, "casualties[0].position[1]",
                          "an integer of 400 digits"),
    "invalid yaml": (GOOD.replace("bounds: [0, 0, 20, 20]", "bounds: [0, 0, 20, 20"), None, "", "invalid YAML"),
}


@pytest.mark.parametrize("command", ["run", "validate"])
@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_scenario_exits_2_with_one_message(case, command, write_scenario, capsys):
    text, line, field, words = CASES[case]
    path = write_scenario(text)
    args = [command, path] + (["--headless"] if command == "run" else [])
    assert main(args) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    message = lines[0]
    assert path in message and words in message
    if line is not None:
        assert f"{path}:{line}:" in message
    else:
        assert f"{path}:" in message
    assert field in message
    assert "Traceback" not in captured.err + captured.out


@pytest.mark.parametrize("command", ["run", "validate"])
def test_missing_file_exits_2(command, tmp_path, capsys):
    path = str(tmp_path / "nowhere.yaml")
    assert main([command, path]) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"error: {path}: file not found"


def test_valid_file_validates(write_scenario, capsys):
    path = write_scenario(GOOD)
    assert main(["validate", path]) == 0
    assert "ok: scenario 't', 1 casualties" in capsys.readouterr().out


def test_repository_scenarios_validate(scenario_dir, capsys):
    for path in sorted(scenario_dir.glob("*.yaml")):
        assert main(["validate", str(path)]) == 0, path


def test_replay_of_a_missing_or_broken_journal_exits_2(tmp_path, capsys):
    assert main(["replay", str(tmp_path / "none.jsonl"), "--headless"]) == 2
    bad = tmp_path / "bad.jsonl"
    bad.write_text('{"type": "snapshot"\n')
    assert main(["replay", str(bad), "--headless"]) == 2
    assert f"{bad}:1:" in capsys.readouterr().err


def _snapshot(**changes) -> dict:
    """A small snapshot record the operator view can draw, with ``changes`` applied."""
    snap = {"type": "snapshot", "t": 1.5, "nodes": [[0, "Mission", "RUNNING", ""], [1, "Setup", "SUCCESS", "ok"]],
            "changes": [["Setup", "SUCCESS", "ok"]], "window": None, "gimbal": {"yaw_deg": 10.0, "limit_deg": 170.0},
            "robot": {"x": 1.0, "y": 2.0, "yaw_deg": 45.0, "state": "standing"}, "reports": 0,
            "casualties": [{"track": 1, "casualty_id": None, "state": "approach", "odom": [3.0, 4.0], "fields": {}}]}
    snap.update(changes)
    return snap


@pytest.mark.parametrize("field, value", [
    ("t", "soon"), ("t", float("nan")), ("changes", [["Setup", "SUCCESS"]]), ("changes", None),
    ("nodes", [[10**30, "Mission", "RUNNING", ""]]),
    ("robot", {"x": 1.0, "y": 2.0, "state": "standing"}), ("gimbal", {"yaw_deg": float("inf"), "limit_deg": 170.0}),
    ("casualties", [{"track": 1, "casualty_id": None, "state": "approach", "odom": [3.0], "fields": {}}]),
    ("window", {"name": "face"}), ("reports", True),
    ("window", {"name": "multiview", "remaining_s": 4.0, "instruction": "walk", "progress": 3}),
    ("site", {"fence": [[0.0, "north"]]}), ("events", [[1.0, "FAULT camera"]]), ("faults", -1),
])
@pytest.mark.parametrize("mode", [["--headless"], ["--speed", "0"]])
def test_a_snapshot_the_view_cannot_draw_is_one_message_naming_line_and_field(tmp_path, capsys, field, value, mode):
    import json

    journal = tmp_path / "run.jsonl"
    good = json.dumps({"type": "header", "scenario": "t"}) + "\n" + json.dumps(_snapshot()) + "\n"
    journal.write_text(good)
    assert main(["replay", str(journal), *mode]) == 0
    capsys.readouterr()
    journal.write_text(good + json.dumps(_snapshot(**{field: value})) + "\n")
    assert main(["replay", str(journal), *mode]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and f"{journal}:3: snapshot {field}: expected" in err, err
