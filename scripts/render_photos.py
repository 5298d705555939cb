"""Re-render the synthetic sample photos in photos/ (deterministic): python scripts/render_photos.py [out_dir]."""

import sys
from pathlib import Path

from occa_build.capture.synth import write_sample_photos

if __name__ == "__main__":
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).resolve().parent.parent / "photos"
    for name in write_sample_photos(out):
        print(out / name)
