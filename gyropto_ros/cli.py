"""``gyropto``: the batch command line. Each subcommand lives in ``gyropto_ros.jobs.<name>``."""

from __future__ import annotations

import argparse
import importlib
import sys

# subcommand -> (module, one-line help)
JOBS = {
    "demo": ("gyropto_ros.jobs.demo", "closed-loop run of wave, sim and controller nodes; summary and plots"),
    "reproduce": ("gyropto_ros.jobs.reproduce", "reproduce the seed paper's figures (batch model, no ROS)"),
    "evaluate": ("gyropto_ros.jobs.evaluate", "semi-active law against fixed c_c over many seas (batch)"),
    "analyze": ("gyropto_ros.jobs.analyze", "summary and plots of a rosbag2 bag of the topic contract"),
    "sweep": ("gyropto_ros.jobs.sweep", "operating envelope over a sea-state scatter on Dask: maps, power "
              "matrix, annual energy"),
}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="gyropto", description=__doc__)
    sub = parser.add_subparsers(dest="job", required=True)
    modules = {}
    for name, (module_name, help_text) in JOBS.items():
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as exc:
            if exc.name != module_name:
                raise  # an import inside the job failed: that error is the one to see
            raise SystemExit(f"gyropto: the module of job '{name}', {module_name}, is not installed") from exc
        modules[name] = module
        p = sub.add_parser(name, help=help_text, description=help_text)
        module.add_arguments(p)
    args = parser.parse_args(argv)
    return int(modules[args.job].run(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
