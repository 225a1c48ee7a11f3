"""``evtol-planner``: plan, simulate (re-simulate), rotor analysis, trim, the end-to-end run over
ROS, recordings (info, rerun, recover, replay) and the studies."""
from __future__ import annotations

import sys

from .parser import build_parser


def main(argv=None):
    args = build_parser().parse_args(argv)
    from ..config import ConfigError
    from ..plan import PlanFileError
    from ..request import RequestError
    from evtol_planner.studies.sweep import StudyError
    from ..telemetry.bag import RecordingError
    try:
        return args.func(args)
    except (ConfigError, RequestError, PlanFileError, RecordingError, StudyError, FileNotFoundError) as exc:
        print(f"evtol-planner {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
