"""Packaging a user and an index see: the wheel as pip builds it (no deprecation warning, SPDX
license, classifiers, URLs, engines as extras), CITATION.cff, the changelog, ``landing --version``,
and a simulator whose engine is not installed."""

from __future__ import annotations

import email
import importlib.metadata
import json
import re
import shutil
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path

import pytest

import landing

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def built_wheel(tmp_path_factory):
    """``pip wheel -v --no-deps .`` of a copy of the sources in a temporary folder (pip's own build
    isolation, so the build backend is the one pyproject.toml asks for); (wheel path, stderr)."""
    tmp = tmp_path_factory.mktemp("wheel")
    src = tmp / "src"
    src.mkdir()
    for name in ("pyproject.toml", "README.md", "LICENSE"):
        if (ROOT / name).exists():  # a missing LICENSE fails the license test, not the build
            shutil.copy2(ROOT / name, src / name)
    for name in ("core", "plugins"):
        shutil.copytree(ROOT / name, src / name, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    out = subprocess.run([sys.executable, "-m", "pip", "wheel", "-v", "--no-deps", "-w", str(tmp / "dist"), "."],
                         cwd=src, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-3000:]
    (wheel,) = (tmp / "dist").glob("landing-*.whl")
    return wheel, out.stderr


def _metadata(wheel: Path) -> email.message.Message:
    with zipfile.ZipFile(wheel) as zf:
        (name,) = [n for n in zf.namelist() if n.endswith(".dist-info/METADATA")]
        return email.message_from_string(zf.read(name).decode())


@pytest.mark.slow
def test_building_the_wheel_prints_no_deprecation_warning(built_wheel):
    _, stderr = built_wheel
    lines = [line for line in stderr.splitlines() if "deprecat" in line.lower()]
    assert not lines, "\n".join(lines)


@pytest.mark.slow
def test_the_wheel_has_an_spdx_license_and_ships_the_license_file(built_wheel):
    wheel, _ = built_wheel
    meta = _metadata(wheel)
    assert meta["License-Expression"] == "MIT"
    assert meta.get_all("License-File") == ["LICENSE"]
    assert not any(c.startswith("License ::") for c in meta.get_all("Classifier"))  # PEP 639: the expression only
    with zipfile.ZipFile(wheel) as zf:
        (lic,) = [n for n in zf.namelist() if n.endswith(".dist-info/licenses/LICENSE")]
        assert zf.read(lic).decode().startswith("MIT License")


@pytest.mark.slow
def test_the_wheel_carries_classifiers_urls_and_one_version(built_wheel):
    wheel, _ = built_wheel
    meta = _metadata(wheel)
    assert meta["Version"] == landing.__version__
    classifiers = meta.get_all("Classifier")
    for c in ("Programming Language :: Python :: 3.11", "Intended Audience :: Science/Research", "Typing :: Typed"):
        assert c in classifiers
    urls = dict(u.split(", ", 1) for u in meta.get_all("Project-URL"))
    assert urls["Paper"] == "https://doi.org/10.1007/s10514-024-10162-8"


@pytest.mark.slow
def test_pybullet_and_jsbsim_are_extras_and_mujoco_a_range(built_wheel):
    wheel, _ = built_wheel
    meta = _metadata(wheel)
    reqs = meta.get_all("Requires-Dist")
    base = [r for r in reqs if "extra ==" not in r]
    names = {re.match(r"[A-Za-z0-9_.-]+", r).group(0).lower() for r in base}
    assert "mujoco" in names and not names & {"pybullet", "jsbsim"}
    (mujoco,) = [r for r in base if r.lower().startswith("mujoco")]
    assert "==" not in mujoco and ">=" in mujoco and "<" in mujoco.replace(">=", "")
    assert {"pybullet", "jsbsim", "all", "test"} <= set(meta.get_all("Provides-Extra"))
    extra = {e: [r for r in reqs if re.search(rf"extra == ['\"]{e}['\"]", r)] for e in ("pybullet", "jsbsim", "all", "render",
                                                                                        "test")}
    assert any(r.startswith("pybullet") for r in extra["pybullet"])
    assert any(r.startswith("jsbsim") for r in extra["jsbsim"])
    assert any(r.startswith("landing[") and "pybullet" in r and "jsbsim" in r for r in extra["all"])
    # the test command installs every engine and the render tools
    assert any(r.startswith("landing[") and {"all", "render"} <= set(r[8:r.index("]")].split(","))
               for r in extra["test"])
    assert any(r.startswith("pygame") for r in extra["render"]) and any(r.startswith("imageio") for r in extra["render"])


def test_sb3_and_torch_are_an_extra_only(built_wheel):
    """Deep RL (issue 24): PyTorch is never pulled by the base install."""
    wheel, _ = built_wheel
    reqs = _metadata(wheel).get_all("Requires-Dist")
    base = {re.match(r"[A-Za-z0-9_.-]+", r).group(0).lower() for r in reqs if "extra ==" not in r}
    assert not base & {"torch", "stable-baselines3"}
    sb3 = [r for r in reqs if re.search(r"extra == ['\"]sb3['\"]", r)]
    assert any(r.startswith("stable-baselines3") for r in sb3) and any(r.startswith("torch") for r in sb3)


def test_citation_cff_cites_this_software_and_the_paper():
    yaml = pytest.importorskip("yaml")  # in the test extra
    cff = yaml.safe_load((ROOT / "CITATION.cff").read_text())
    assert cff["cff-version"] == "1.2.0" and cff["type"] == "software"
    assert cff["version"] == landing.__version__ and cff["license"] == "MIT"
    (paper,) = [r for r in cff["references"] if r["type"] == "article"]
    assert [a["family-names"] for a in paper["authors"]] == ["Goldschmid", "Ahmad"]
    assert (paper["journal"], paper["volume"], paper["issue"], paper["year"]) == ("Autonomous Robots", 48, 4, 2024)
    assert paper["doi"] == "10.1007/s10514-024-10162-8"


def test_changelog_covers_the_current_version():
    text = (ROOT / "CHANGELOG.md").read_text()
    assert text.startswith("# Changelog")
    assert f"## {landing.__version__}" in text


def _landing(*args: str, hide: tuple[str, ...] = ()) -> subprocess.CompletedProcess:
    """The CLI in a fresh interpreter in which the modules ``hide`` cannot be imported."""
    code = f"import sys; sys.modules.update(dict.fromkeys({list(hide)!r})); from landing.cli import main; main()"
    return subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, timeout=300)


def test_version_names_landing_python_mujoco_and_every_extra():
    out = _landing("--version")
    assert out.returncode == 0, out.stderr
    line = out.stdout.strip()
    assert "\n" not in line
    assert line.startswith(f"landing {landing.__version__} (Python {sys.version.split()[0]})")
    assert f"mujoco {importlib.metadata.version('mujoco')}" in line
    for dist in ("pybullet", "jsbsim"):
        assert f"{dist} {importlib.metadata.version(dist)}" in line


def test_version_names_the_install_of_a_missing_extra(monkeypatch):
    from landing.cli import about

    real = importlib.metadata.version

    def version(dist: str) -> str:
        if dist == "jsbsim":
            raise importlib.metadata.PackageNotFoundError(dist)
        return real(dist)

    monkeypatch.setattr(importlib.metadata, "version", version)
    assert "jsbsim not installed (pip install 'landing[jsbsim]')" in about.version_report()


@pytest.mark.parametrize("sim", ["pybullet", "jsbsim"])
def test_a_simulator_not_installed_is_one_line_naming_its_extra(sim):
    out = _landing("eval", "--controller", "pi", "--sim", sim, "--scenarios", "static", "--trials", "1",
                   "--workers", "1", "--quiet", hide=(sim,))
    assert out.returncode == 1
    assert out.stderr.count("\n") == 1, out.stderr
    assert f"simulator '{sim}' is not installed: pip install 'landing[{sim}]'" in out.stderr


def test_matrix_by_default_flies_the_installed_simulators_and_names_the_others():
    out = _landing("matrix", "--controllers", "pi", "--scenarios", "static", "--trials", "1", "--json", "--quiet",
                   hide=("pybullet", "jsbsim"))
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)["simulators"] == ["mujoco"]
    for sim in ("pybullet", "jsbsim"):
        assert f"simulator '{sim}' left out, not installed (pip install 'landing[{sim}]')" in out.stderr


def test_plugins_marks_a_simulator_that_is_not_installed():
    out = _landing("plugins", "--json", hide=("pybullet",))
    sims = {c["name"]: c["missing"] for c in json.loads(out.stdout)["components"]["simulator"]}
    assert sims == {"jsbsim": [], "mujoco": [], "pybullet": ["landing[pybullet]"]}


def test_plugins_is_readable_at_80_columns_off_a_terminal():
    out = subprocess.run([sys.executable, "-c", "from landing.cli import main; main()", "plugins"],
                         capture_output=True, text=True, timeout=300, env={**_env(), "COLUMNS": "80"})
    assert out.returncode == 0, out.stderr
    assert max(len(line) for line in out.stdout.splitlines()) <= 80
    flat = " ".join(out.stdout.split())
    from landing.registry import build_registry

    reg = build_registry()
    for kind, table in reg.components.items():
        for comp in table.values():
            assert " ".join(textwrap.wrap(f"{comp.name} {comp.summary}")) in flat, (kind, comp.name)


def _env() -> dict[str, str]:
    import os

    return dict(os.environ)


def test_a_component_names_what_installs_its_engine_and_a_bad_requires_is_refused():
    from dataclasses import dataclass

    from landing.errors import MissingDependencyError, PluginError
    from landing.registry import build_registry

    @dataclass(frozen=True)
    class Cfg:
        pass

    class Plugin:
        def __init__(self, requires):
            self.requires = requires

        @landing.hookimpl
        def landing_register_simulators(self, register):
            register("ghost", Cfg, lambda config, **kw: None, requires=self.requires)

    reg = build_registry(entry_points=False, plugins=[Plugin({"no_such_engine_xyz": "ghost-engine[all]"})])
    comp = reg.get("simulator", "ghost")
    assert comp.missing() == ["ghost-engine[all]"] and not comp.installed and hash(comp)
    with pytest.raises(MissingDependencyError, match=r"simulator 'ghost' is not installed: pip install "
                                                     r"'ghost-engine\[all\]'"):
        reg.build("simulator", "ghost")
    with pytest.raises(PluginError, match="requires of simulator 'ghost' must map module names"):
        build_registry(entry_points=False, plugins=[Plugin({"engine": ""})])
