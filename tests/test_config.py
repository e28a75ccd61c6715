"""Every kind of config error is caught, named by file and dotted key, and never a traceback."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from rasmc_offboard.core import config
from rasmc_offboard.core.profile import CONFIG_DIR, Profile, load_profile, profile_data
from rasmc_offboard.core.scenario import Scenario, load_scenario, shipped_scenarios


def paper_dict() -> dict:
    return yaml.safe_load((CONFIG_DIR / "paper.yaml").read_text())


def problems(data: dict, cls=Profile) -> list[str]:
    with pytest.raises(config.ConfigError) as info:
        config.build(cls, data, "test.yaml")
    return info.value.lines()


def test_shipped_profiles_and_scenarios_load() -> None:
    for path in CONFIG_DIR.glob("*.yaml"):
        config.build(Profile, profile_data(path), str(path))
    for name in shipped_scenarios():
        load_scenario(name)


def test_paper_profile_has_the_papers_numbers() -> None:
    p = load_profile("paper")
    assert p.vehicle.mass_kg == 1.2
    assert p.vehicle.inertia_kgm2 == (1.25, 1.25, 1.25)
    assert p.vehicle.drag_rotational_nms_rad == (1.49e-3, 1.35e-2, 1.6e-4)
    g = p.controllers.rasmc
    assert g.position.gamma == (0.4, 2.0, 0.5) and g.position.lam == (1.2, 1.2, 1.5)
    assert g.attitude.gamma == (0.05, 0.01, 0.01) and g.attitude.a == (2.0, 2.0, 2.0)
    assert (p.loops.position_hz, p.loops.attitude_hz) == (50.0, 200.0)


def test_unknown_key_is_an_error_with_a_suggestion() -> None:
    data = paper_dict()
    data["controllers"]["rasmc"]["position"]["gama"] = [1, 1, 1]
    lines = problems(data)
    assert lines == ["test.yaml: controllers.rasmc.position.gama: unknown key (did you mean 'gamma'?)"]


def test_missing_key() -> None:
    data = paper_dict()
    del data["vehicle"]["mass_kg"]
    assert any("vehicle.mass_kg: missing" in line for line in problems(data))


@pytest.mark.parametrize(("path", "value", "expected"), [
    (("vehicle", "mass_kg"), -1.0, "vehicle.mass_kg: must be > 0, got -1"),
    (("vehicle", "mass_kg"), "heavy", "vehicle.mass_kg: expected a number, got 'heavy'"),
    (("vehicle", "mass_kg"), True, "vehicle.mass_kg: expected a number, got True"),
    (("vehicle", "inertia_kgm2"), [1.0, 1.0], "vehicle.inertia_kgm2: expected a list of 3 values, got 2"),
    (("vehicle", "inertia_kgm2"), [1.0, 0.0, 1.0], "vehicle.inertia_kgm2[1]: must be > 0, got 0"),
    (("loops", "attitude_hz"), 0, "loops.attitude_hz: must be > 0, got 0"),
    (("controllers", "rasmc", "position", "gamma"), [0.4, -2.0, 0.5],
     "controllers.rasmc.position.gamma[1]: must be >= 0, got -2"),
    (("vehicle",), "nope", "vehicle: expected a mapping, got 'nope'"),
    (("vehicle", "mass_kg"), float("nan"), "vehicle.mass_kg: expected a finite number, got nan"),
])
def test_type_and_range_errors(path: tuple[str, ...], value: object, expected: str) -> None:
    data = paper_dict()
    node = data
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    assert f"test.yaml: {expected}" in problems(data)


def test_all_problems_reported_at_once() -> None:
    data = paper_dict()
    data["vehicle"]["mass_kg"] = 0
    data["loops"]["position_hz"] = -5
    data["typo"] = 1
    assert len(problems(data)) == 3


def test_cross_field_checks() -> None:
    data = paper_dict()
    data["loops"]["attitude_hz"] = 25.0
    assert any("loops.attitude_hz: must be at least position_hz" in line for line in problems(data))
    data = paper_dict()
    data["loops"]["position_hz"] = 30.0  # 33.3 ms is not a whole number of 1 ms steps
    assert any("whole number of physics steps" in line for line in problems(data))
    data = paper_dict()
    data["limits"]["thrust_max_n"] = 5.0
    assert any("cannot hover" in line for line in problems(data))


def test_scenario_errors() -> None:
    base = {"name": "s", "duration_s": 10, "trajectory": {"kind": "helix"}}
    assert any("trajectory.kind: expected one of" in line
               for line in problems({**base, "trajectory": {"kind": "spiral"}}, Scenario))
    assert any("phases[0].end_s: is past duration_s" in line
               for line in problems({**base, "phases": [{"name": "a", "start_s": 0, "end_s": 11}]}, Scenario))
    assert any("disturbances[0].end_s: must be after start_s" in line
               for line in problems({**base, "disturbances": [{"start_s": 5, "end_s": 4}]}, Scenario))
    assert any("motor_faults[0].motor: must be <= 4" in line
               for line in problems({**base, "motor_faults": [{"start_s": 1, "motor": 5}]}, Scenario))
    assert any("trajectory.waypoints: needs at least two" in line
               for line in problems({**base, "trajectory": {"kind": "waypoints"}}, Scenario))


def test_libyamls_parser_reads_every_shipped_file_as_the_pure_python_one_does() -> None:
    """``read_yaml`` parses with libyaml when PyYAML has it (config.FAST_LOADER): the same data, or it is wrong."""
    assert config.FAST_LOADER is yaml.CSafeLoader  # PyPI's wheels carry libyaml: the fast path is what is tested
    files = [*CONFIG_DIR.glob("*.yaml"), *(CONFIG_DIR / "scenarios").glob("*.yaml")]
    assert len(files) > 10
    for path in files:
        assert config.read_yaml(path) == yaml.safe_load(path.read_text()), path


def test_a_tab_is_named_in_the_yaml_error(tmp_path: Path) -> None:
    """libyaml's message leaves the character out; the pure-Python parser's, which ``read_yaml`` gives, names it."""
    bad = tmp_path / "tab.yaml"
    bad.write_text("vehicle:\n\tmass_kg: 1\n")
    with pytest.raises(config.ConfigError) as info:
        config.read_yaml(bad)
    assert "not valid YAML at line 2, column 1: found character '\\t' that cannot start any token" \
        in info.value.lines()[0]


def test_yaml_syntax_and_missing_file(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("vehicle: [1, 2\n")
    with pytest.raises(config.ConfigError) as info:
        config.read_yaml(bad)
    assert "not valid YAML at line" in info.value.lines()[0]
    with pytest.raises(config.ConfigError) as info:
        config.read_yaml(tmp_path / "absent.yaml")
    assert "cannot read" in info.value.lines()[0]


def test_profile_inheritance_overrides_and_detects_cycles(tmp_path: Path) -> None:
    child = tmp_path / "child.yaml"
    child.write_text("base: paper\nname: child\nvehicle: {mass_kg: 1.5}\n")
    p = load_profile(str(child))
    assert p.vehicle.mass_kg == 1.5 and p.vehicle.inertia_kgm2 == (1.25, 1.25, 1.25)
    loop = tmp_path / "loop.yaml"
    loop.write_text(f"base: {loop}\nname: loop\n")
    with pytest.raises(config.ConfigError, match="includes itself"):
        load_profile(str(loop))


def test_a_directory_named_like_a_profile_or_scenario_does_not_hide_it(tmp_path: Path,
                                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    """``sitl --out f450`` or ``--out motor_loss_30`` makes such a directory, and the next run from there read
    ``--config f450`` as that directory ("f450: cannot read: Is a directory"). A name is a path only when it
    names a file (or ends in .yaml)."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "f450").mkdir()
    (tmp_path / "motor_loss_30").mkdir()
    assert load_profile("f450").name == load_profile(str(CONFIG_DIR / "f450.yaml")).name
    assert load_scenario("motor_loss_30").name == "motor_loss_30"
    (tmp_path / "mine").write_text("base: f450\nname: mine\n")  # a file without a suffix is still a path
    assert load_profile("mine").name == "mine"


def run_cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "rasmc_offboard.cli", *args], capture_output=True, text=True,
                          timeout=120)


def test_check_config_cli(tmp_path: Path) -> None:
    ok = run_cli("check-config", str(CONFIG_DIR / "paper.yaml"))
    assert ok.returncode == 0, ok.stderr
    ok = run_cli("check-config", str(CONFIG_DIR / "scenarios" / "paper_helix.yaml"))
    assert ok.returncode == 0 and "valid scenario" in ok.stdout
    data = paper_dict()
    data["vehicle"]["mass_kg"] = -2
    data["controllers"]["rasmc"]["attitude"]["cc"] = 1
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(data))
    result = run_cli("check-config", str(bad))
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert sorted(lines) == [f"{bad}: controllers.rasmc.attitude.cc: unknown key (did you mean 'c'?)",
                             f"{bad}: vehicle.mass_kg: must be > 0, got -2"]
    assert "Traceback" not in result.stderr
    garbage = tmp_path / "garbage.yaml"
    garbage.write_text(":\n  - [\n")
    result = run_cli("check-config", str(garbage))
    assert result.returncode == 2 and "not valid YAML" in result.stderr and "Traceback" not in result.stderr
