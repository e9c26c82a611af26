"""Shared fixtures: the repository's bundled data and the `cairn` CLI to compare with."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
MASTCAM = ROOT / "assets" / "demo" / "marsdata" / "images"
SEQUENCE = ROOT / "assets" / "demo" / "sequence"
PRESETS = ROOT / "presets"


def cli_binary() -> str:
    """The `cairn` binary: $CAIRN_BIN (the test script sets it), else one built in target/."""
    env = os.environ.get("CAIRN_BIN")
    if env:
        return env
    target = Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    for profile in ("release", "debug"):
        b = target / profile / "cairn"
        if b.exists():
            return str(b)
    found = shutil.which("cairn")
    if found:
        return found
    pytest.fail("no cairn binary: build it (cargo build) or set CAIRN_BIN")


def cli_run(input_path: Path, preset: Path | None, out: Path) -> list[dict]:
    """`cairn run` on `input_path`, its JSONL read back."""
    cmd = [cli_binary(), "run", "--input", str(input_path), "--out", str(out), "--jobs", "1"]
    if preset is not None:
        cmd += ["--preset", str(preset)]
    subprocess.run(cmd, check=True, capture_output=True)
    return [json.loads(line) for line in out.read_text().splitlines()]


@pytest.fixture(scope="session")
def mastcam_cli(tmp_path_factory: pytest.TempPathFactory) -> list[dict]:
    return cli_run(MASTCAM, PRESETS / "mars_mastcam.ron", tmp_path_factory.mktemp("cli") / "mastcam.jsonl")


@pytest.fixture(scope="session")
def sequence_cli(tmp_path_factory: pytest.TempPathFactory) -> list[dict]:
    return cli_run(SEQUENCE, PRESETS / "faster_hazcam.ron", tmp_path_factory.mktemp("cli") / "sequence.jsonl")


def without_timings(record: dict) -> dict:
    """A record with what varies from run to run (timings) and the maps taken out."""
    return {k: v for k, v in record.items() if k not in ("timings_ms", "maps")}


def untracked(record: dict) -> dict:
    """A record as a single-frame call gives it: no track ids (tracking needs the sequence)."""
    r = without_timings(record)
    r["hazards"] = [{**h, "track_id": None} for h in r["hazards"]]
    return r
