"""Look at a clip: kinematic replay with its object (contact bodies highlighted red while
their label is on) to MP4, a PNG timeline of the contact labels, or a web page to scrub
it with its labels and far variant.

    python tools/show_clip.py data/humoto_clips/sit_and_squat.npz --video out.mp4 \
        --timeline out.png
    python tools/show_clip.py data/humoto_clips/kick_chair.npz --viewer [--port 8080]
"""

from __future__ import annotations

import sys
from pathlib import Path

from contactmimic.utils.gl_backend import choose_offscreen_gl

choose_offscreen_gl()  # before MuJoCo is imported (below)

from contactmimic.cli.args import PORT, Parser, summary  # noqa: E402
from contactmimic.errors import ContactMimicError  # noqa: E402
from contactmimic.motion.clip import load_clip  # noqa: E402
from contactmimic.robots.g1 import constants as g1  # noqa: E402
from contactmimic.viewer.clip_media import plot_timeline, render_video  # noqa: E402
from contactmimic.viewer.clip_viewer import serve_clip  # noqa: E402
from contactmimic.viewer.server import DEFAULT_HOST, DEFAULT_PORT  # noqa: E402


def main() -> int:
    p = Parser(description=summary(__doc__))
    p.add_argument("clip", type=Path)
    p.add_argument("--video", type=Path, default=None)
    p.add_argument("--timeline", type=Path, default=None)
    p.add_argument("--viewer", action="store_true", help="serve a web page to scrub the clip")
    p.add_argument("--host", default=DEFAULT_HOST,
                   help="viewer address (default: this machine only; 0.0.0.0 exposes it)")
    p.add_argument("--port", type=PORT, default=DEFAULT_PORT)
    args = p.parse_args()
    try:
        if args.viewer:
            return serve_clip(args.clip, args.host, args.port)
        clip = load_clip(args.clip, expected_joint_names=g1.JOINT_NAMES)
        if args.video:
            print(f"wrote {render_video(clip, args.video)}")
        if args.timeline:
            print(f"wrote {plot_timeline(clip, args.timeline)}")
    except ContactMimicError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
