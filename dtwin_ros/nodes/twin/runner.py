"""What a twin node does as its own process (started by nodes/run.py run_node), as ROS 2 users run
nodes:

    battery --ros-args --params-file config/roam_air.yaml -p n_steps:=3000 -r __ns:=/bench
    python -m dtwin_ros.nodes.twin.battery --ros-args ...   (the same)

rclpy parses the ROS arguments (`-p name:=value`, `--params-file FILE` with `/**` and per-node
blocks, `-r from:=to`, `-r __node:=`, `-r __ns:=`, `--log-level`); the node declares the schema's
parameters (defaults: the bundled config/roam_air.yaml) and its run options
(nodes/twin/run_params.py), checks every value through dtwin_ros.params and honours remaps.
A relative map file is looked up next to each --params-file (last first), then in the current
directory. Exit codes: 0 when the run is finished (its last messages acknowledged), 2 with one
line on stderr for bad arguments or parameters, 3 when the node fails (a missing input, ...),
130 when stopped early (Ctrl-C, SIGTERM).
"""

from __future__ import annotations

import argparse
from collections.abc import Callable, Sequence
from contextlib import ExitStack
from pathlib import Path
from typing import Any

from dtwin_ros.nodes.run import EXIT_INTERRUPTED, EXIT_NODE_FAILED


def node_values(config: Any, role: str) -> dict[str, Any]:
    """The node's parameter values with map files as absolute paths."""
    from dtwin_ros.params import SCHEMA
    values = dict(config.node(role))
    for key, spec in SCHEMA[role].items():
        if spec.check == 'file':
            values[key] = str(config.map_path(role, key))
    return values


def params_files(argv: Sequence[str]) -> list[Path]:
    """The `--params-file` arguments inside `--ros-args ... [--]` sections, in order (rcl reads
    the same files; these only locate the map files they name)."""
    files, in_ros, i = [], False, 0
    while i < len(argv):
        arg = argv[i]
        if arg == '--ros-args':
            in_ros = True
        elif arg == '--' and in_ros:
            in_ros = False
        elif in_ros and arg == '--params-file' and i + 1 < len(argv):
            files.append(Path(argv[i + 1]))
            i += 1
        elif in_ros and arg.startswith('--params-file='):
            files.append(Path(arg.split('=', 1)[1]))
        i += 1
    return files


def map_resolver(files: Sequence[Path]) -> Callable[[str, str], str]:
    """resolve(key, value): the map file a parameter names, as an absolute path."""
    folders = [f.resolve().parent for f in reversed(files)] + [Path.cwd()]

    def resolve(key: str, value: str) -> str:
        path = Path(value)
        if path.is_absolute():
            return str(path)
        for folder in folders:
            if (folder / path).is_file():
                return str((folder / path).resolve())
        return str((folders[0] / path).resolve())  # build_model reports it as not found
    return resolve


def build_parser(role: str) -> argparse.ArgumentParser:
    from dtwin_ros.nodes.twin.run_params import run_parameters
    from dtwin_ros.params import SCHEMA, SHARED
    lines = [f'  {k}: {spec.doc}' for k, spec in {**SHARED, **SCHEMA[role]}.items()]
    lines += [f'  {k}: {doc} (default {default!r})' for k, (default, doc)
              in run_parameters(role).items()]
    return argparse.ArgumentParser(
        prog=role, formatter_class=argparse.RawDescriptionHelpFormatter,
        description=f'dtwin_ros {role} node. Takes the standard ROS 2 arguments:\n'
        f'  {role} --ros-args --params-file FILE -p name:=value -r from:=to '
        '[-r __node:=NAME] [-r __ns:=NS] [--log-level LEVEL]\n'
        'Defaults are the bundled config/roam_air.yaml. Parameters:\n' + '\n'.join(lines))


def make_node(cls: Any, config: Any, files: Sequence[Path], context: Any) -> Any:
    """The node with its parameters from the context's ROS arguments."""
    return cls(node_values(config, cls.ROLE), None, context=context,
               resolve=map_resolver(files))


def from_arguments(cls: Any, ros_argv: list[str]) -> Any:
    """The node with its parameters from the ROS arguments, its kernels loaded."""
    from dtwin_ros.nodes.twin.warmup import compile_kernels
    from dtwin_ros.params import DEFAULT_CONFIG, build_models, load_config
    config = load_config(DEFAULT_CONFIG)
    node = make_node(cls, config, params_files(ros_argv), None)
    # load every kernel from numba's cache now, before the start handshake: loaded at the first
    # steps instead, it stalled the graph for seconds on a busy machine
    compile_kernels(build_models(config)._replace(**{cls.ROLE: node.model}))
    return node


def spin_until_done(node: Any, executor: Any) -> None:
    """Until the node finishes or fails, in slices (signals are handled between them)."""
    cleanup = ExitStack()
    ticker = None
    if node.options.realtime:
        from dtwin_ros.nodes.twin.realtime import Ticker, frozen_gc
        ticker = Ticker([node])
        cleanup.enter_context(frozen_gc())
    with cleanup:
        while not node.done.done():
            if ticker is not None:
                ticker.spin(executor, 0.1)
            else:
                executor.spin_until_future_complete(node.done, timeout_sec=0.1)


def finish(node: Any, interrupted: bool) -> tuple[int, str | None]:
    """Its last messages acknowledged; (0, None), (3, the failure) or (130, None)."""
    from rclpy.duration import Duration
    if interrupted:
        return EXIT_INTERRUPTED, None
    if node.error is None:
        for pub in node.output_publishers():
            pub.wait_for_all_acked(Duration(seconds=2.0))
    node.status_publisher().wait_for_all_acked(Duration(seconds=1.0))  # report, error
    return (EXIT_NODE_FAILED, node.error) if node.error is not None else (0, None)
