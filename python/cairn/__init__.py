"""cairn: saliency-based rock hazard detection for planetary rover images.

The engine is cairn's Rust crate; this package is its binding (distribution ``cairn-hazards``).

- :class:`Preset` every parameter of the detector, loaded and checked as ``cairn run --preset``
  checks it; attribute access to its fields (``preset.rudinac.w_i``), ``replace`` for changes.
- :class:`Rig` a rectified stereo rig (``rig.ron``).
- :class:`Detector` ``detect(rgb)``, ``detect_pair(left, right, rig)``, ``detect_file(path)``:
  each returns the frame's JSONL record as a dict, with the maps as numpy arrays under ``"maps"``.
- :func:`run` what ``cairn run --input`` does to a path (tracking and JSONL included).
- :func:`load_image`, :func:`decode_image`, :func:`load_disparity` the engine's own readers.
- :mod:`cairn.ray` archive mining on Ray (``pip install 'cairn-hazards[ray]'``).

Every failure raises :class:`CairnError` (a ``ValueError``) with the CLI's one-line message.
"""

from ._cairn import (
    MAP_NAMES,
    CairnError,
    CairnWarning,
    Detector,
    Preset,
    Rig,
    Section,
    __version__,
    decode_image,
    load_disparity,
    load_image,
    run,
)

__all__ = [
    "MAP_NAMES",
    "CairnError",
    "CairnWarning",
    "Detector",
    "Preset",
    "Rig",
    "Section",
    "__version__",
    "decode_image",
    "load_disparity",
    "load_image",
    "run",
]
