"""Mine an image archive for images of interest with cairn on Ray.

    python mine_archive.py IMAGES OUT [--preset P] [--address ray://head:10001] [--top 20] [--by hazards]

IMAGES: a folder (searched recursively), or a text file with one path or URI (s3://…) per line.
Writes OUT/images/ and OUT/hazards/ as Parquet, and prints the top images by the chosen score.
Without --address it starts a Ray on this machine (every core); with it, it joins a cluster.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import ray

import cairn
import cairn.ray as cray


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("images")
    ap.add_argument("out")
    ap.add_argument("--preset", default=None, help="a preset file (the default preset when omitted)")
    ap.add_argument("--address", default=None, help="a Ray cluster to join (ray://head:10001, or auto)")
    ap.add_argument("--top", type=int, default=20)
    ap.add_argument("--by", default="hazards", choices=cray.SCORES)
    args = ap.parse_args()

    ray.init(address=args.address)
    src = Path(args.images)
    paths = src.read_text().split() if src.is_file() and src.suffix == ".txt" else src
    try:
        found = cray.detect(paths, args.preset, out=args.out)
    except cairn.CairnError as e:
        print(f"mine_archive: {e}", file=sys.stderr)
        return 1
    images = found.images.to_pandas()
    failed = images[images["error"].notna()]
    for _, row in failed.iterrows():
        print(f"mine_archive: skipped {row['path']}: {row['error']}", file=sys.stderr)
    print(cray.rank(images, args.by, top=args.top).to_string(index=False))
    print(f"{len(images)} images, {len(failed)} skipped; tables in {args.out}/images and {args.out}/hazards")
    return 0


if __name__ == "__main__":
    sys.exit(main())
