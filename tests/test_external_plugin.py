"""A third-party plugin distribution, with its own entry-point metadata, is found by `landing plugins`."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _readme_plugin() -> str:
    """The "Write a plugin" example of the README, verbatim: the test keeps the README true."""
    text = (ROOT / "README.md").read_text()
    section = text[text.index("## Write a plugin"):]
    return section[section.index("```python") + len("```python"):section.index("```", section.index("```python") + 3)]


PLUGIN = _readme_plugin()


def _install(site: Path) -> None:
    """Lay the distribution out as pip does: the module plus a .dist-info with entry_points.txt."""
    (site / "landing_circle.py").write_text(PLUGIN)
    info = site / "landing_circle-0.3.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: landing-circle\nVersion: 0.3.1\n")
    (info / "entry_points.txt").write_text("[landing]\ncircle = landing_circle\n")
    (info / "RECORD").write_text("")


def _landing(args: list[str], site: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(site) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    code = "from landing.cli import main; main()"
    return subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, env=env, timeout=120)


def test_landing_plugins_finds_an_installed_third_party_plugin(tmp_path):
    _install(tmp_path)
    out = _landing(["plugins", "--json"], tmp_path)
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout)
    plugin = next(p for p in data["plugins"] if p["name"] == "landing_circle")
    assert plugin["version"] == "0.3.1" and plugin["distribution"] == "landing-circle"
    assert {"kind": "platform_motion", "name": "circle"} in plugin["components"]
    assert any(c["name"] == "circle" for c in data["components"]["platform_motion"])
    readme = (ROOT / "README.md").read_text()
    assert '[project.entry-points.landing] circle = "landing_circle"' in readme  # what _install lays out


def test_third_party_motion_passes_the_conformance_check(tmp_path):
    _install(tmp_path)
    code = textwrap.dedent("""
        from landing.registry import build_registry
        from landing.testing import check_platform_motion
        reg = build_registry()
        print(check_platform_motion(reg.get("platform_motion", "circle")))
        # a deck carried by the third party's motion: its path, the deck's heave and attitude
        from landing.plugins.motion_deck import ShipConfig
        cfg = ShipConfig(sea_state=2, horizontal="circle", horizontal_config={"radius_m": 2.0})
        print(check_platform_motion(reg.get("platform_motion", "ship"), config=cfg, registry=reg))
    """)
    env = dict(os.environ, PYTHONPATH=str(tmp_path))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "velocity_error_m_s" in out.stdout and "angular_velocity_error_rad_s" in out.stdout


def test_broken_plugin_names_itself(tmp_path):
    _install(tmp_path)
    (tmp_path / "landing_circle.py").write_text("raise RuntimeError('boom')\n")
    out = _landing(["plugins"], tmp_path)
    assert out.returncode == 1
    assert "circle" in out.stderr and "boom" in out.stderr and "Traceback" not in out.stderr


def test_third_party_motion_is_an_evaluation_scenario_with_parameters(tmp_path):
    """`landing eval --scenarios` takes an installed motion, with and without parameters."""
    _install(tmp_path)
    out = _landing(["eval", "--controller", "pi", "--scenarios", "static,circle,circle:radius_m=1.5:speed_m_s=0.4",
                    "--trials", "2", "--noise", "none", "--json"], tmp_path)
    assert out.returncode == 0, out.stderr
    res = json.loads(out.stdout)
    assert list(res["success_rate"]) == ["static", "circle", "circle:radius_m=1.5:speed_m_s=0.4"]
    assert res["scenarios"]["circle"] == {"name": "circle", "motion": "circle", "params": {}}
    assert res["scenarios"]["circle:radius_m=1.5:speed_m_s=0.4"]["params"] == {"radius_m": 1.5, "speed_m_s": 0.4}
    assert res["success_rate"]["circle:radius_m=1.5:speed_m_s=0.4"]["noiseless"] == 1.0  # the PI lands on it


def test_third_party_motion_in_a_toml_scenario_list(tmp_path):
    _install(tmp_path)
    run_file = tmp_path / "conditions.toml"
    run_file.write_text(textwrap.dedent("""
        [[eval.scenarios]]
        name = "wide circle"
        motion = "circle"
        radius_m = 2.0
        [[eval.scenarios]]
        name = "rpm1.6"
    """))
    out = _landing(["eval", "--controller", "pi", "--config", str(run_file), "--trials", "2", "--noise", "none",
                    "--json"], tmp_path)
    assert out.returncode == 0, out.stderr
    res = json.loads(out.stdout)
    assert list(res["success_rate"]) == ["wide circle", "rpm1.6"]
    assert res["scenarios"]["wide circle"] == {"name": "wide circle", "motion": "circle", "params": {"radius_m": 2.0}}
    assert res["scenarios"]["rpm1.6"]["params"] == {"speed_m_s": 1.6, "radius_m": 2.0}
    run_file.write_text('[[eval.scenarios]]\nname = "c"\nmotion = "circle"\nradius = 2.0\n')
    bad = _landing(["eval", "--controller", "pi", "--config", str(run_file)], tmp_path)
    assert bad.returncode == 1 and len(bad.stderr.strip().splitlines()) == 1, bad.stderr
    assert "unknown key 'circle.radius'" in bad.stderr and "radius_m, speed_m_s" in bad.stderr
    run_file.write_text('[[eval.scenarios]]\nname = "c"\nmotion = "cirle"\n')
    bad = _landing(["eval", "--controller", "pi", "--config", str(run_file)], tmp_path)
    assert bad.returncode == 1 and "unknown platform motion 'cirle' (platform motions: circle, eight, incline, orbit, " \
        "rpm, ship, static, stewart, stopgo, wander)" in bad.stderr, bad.stderr
