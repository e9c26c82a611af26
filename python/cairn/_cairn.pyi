"""Type stubs of the native module (cairn's Rust engine)."""

from collections.abc import Iterable, Mapping, Sequence
from os import PathLike
from typing import Any, Literal, TypedDict

import numpy as np
import numpy.typing as npt

__version__: str
MAP_NAMES: list[str]

class CairnError(ValueError):
    """Bad input, a bad preset, a file that cannot be read or written: the CLI's one line."""

class CairnWarning(UserWarning):
    """A frame skipped, or a notice from a run."""

_Path = str | PathLike[str]
_Image = npt.NDArray[np.uint8] | npt.NDArray[np.uint16] | npt.NDArray[np.float32]
MapName = Literal["saliency", "binary", "disparity", "instances", "height", "features"]

class Hazard(TypedDict, total=False):
    bbox: list[int]
    centre_px: list[float]
    area_px: int
    saliency: float
    disparity_px: float | None
    depth_source: Literal["centre", "box_median", "invalid", "none"]
    position_cam_m: list[float] | None
    position_world_m: list[float] | None
    range_m: float | None
    diameter_m: float | None
    height_m: float | None
    height_source: Literal["measured", "golombek"]
    status: Literal["kept", "too_small", "too_large", "too_far", "too_low"]
    track_id: int | None
    score: float
    outline: list[list[int]]

class Maps(TypedDict, total=False):
    saliency: npt.NDArray[np.float32]
    binary: npt.NDArray[np.uint8]
    disparity: npt.NDArray[np.float32] | None
    instances: npt.NDArray[np.uint32] | None
    height: npt.NDArray[np.float32] | None
    features: dict[str, npt.NDArray[np.float32]]

class FrameRecord(TypedDict, total=False):
    frame: int
    image: str
    width: int
    height: int
    disparity_source: Literal["sgm_roi", "sgm_full", "precomputed"] | None
    matched_px: int
    ground: dict[str, Any]
    damaged: dict[str, Any]
    hazards: list[Hazard]
    timings_ms: dict[str, float]

class Detection(FrameRecord, total=False):
    maps: Maps

class Section:
    """A section of a preset, read with attributes."""

    def __getattr__(self, key: str) -> Any: ...
    def to_dict(self) -> dict[str, Any]: ...

class Preset:
    """Every parameter of the detector, checked as `cairn run --preset` checks it."""

    def __init__(self) -> None: ...
    @staticmethod
    def load(path: _Path) -> Preset: ...
    @staticmethod
    def from_ron(text: str, source: str = "<string>") -> Preset: ...
    @staticmethod
    def from_dict(data: Mapping[str, Any]) -> Preset: ...
    def to_ron(self) -> str: ...
    def to_dict(self) -> dict[str, Any]: ...
    def replace(self, changes: Mapping[str, Any]) -> Preset: ...
    def save(self, path: _Path, overwrite: bool = False) -> None: ...
    def __getattr__(self, key: str) -> Any: ...

class Rig:
    """A rectified stereo rig."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    baseline_m: float
    @staticmethod
    def load(path: _Path) -> Rig: ...
    @staticmethod
    def from_ron(text: str, source: str = "<string>") -> Rig: ...
    @staticmethod
    def pinhole(width: int, height: int, fx: float, cx: float, cy: float, baseline_m: float) -> Rig: ...
    def to_ron(self) -> str: ...

_Pose = tuple[Sequence[float], Sequence[float]]

class Detector:
    """The detector: a preset and the engine state reused from call to call."""

    preset: Preset
    def __init__(self, preset: Preset | None = None) -> None: ...
    def detect(self, image: _Image, *, maps: Iterable[MapName] | None = None, name: str = "") -> Detection: ...
    def detect_pair(
        self,
        left: _Image,
        right: _Image,
        rig: Rig,
        *,
        pose: _Pose | None = None,
        disparity: npt.NDArray[np.float32] | None = None,
        maps: Iterable[MapName] | None = None,
        name: str = "",
    ) -> Detection: ...
    def detect_file(
        self,
        path: _Path,
        *,
        data: bytes | None = None,
        maps: Iterable[MapName] | None = None,
        accept_damaged: bool = False,
    ) -> Detection: ...

def load_image(path: _Path, *, accept_damaged: bool = False) -> npt.NDArray[np.uint8] | npt.NDArray[np.float32]: ...
def decode_image(data: bytes, name: str = "<bytes>") -> npt.NDArray[np.uint8] | npt.NDArray[np.float32]: ...
def load_disparity(path: _Path) -> npt.NDArray[np.float32]: ...
def run(
    path: _Path,
    preset: Preset | None = None,
    *,
    out: _Path | None = None,
    jobs: int = 0,
    accept_damaged: bool = False,
    overwrite: bool = False,
) -> list[FrameRecord]: ...
