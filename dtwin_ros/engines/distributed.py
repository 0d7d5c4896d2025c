"""Distributed engine: one OS process per node (started by engines/launcher.py), the drive
source and the recorder in this process; same topics and the same outputs as the composed and
fused engines.

Logs of every child are in `log_dir` (a temporary directory unless given); when the run aborts,
the channels recorded so far are saved there as `partial_outputs.npz` and carried by the error.
"""

from __future__ import annotations

import os
import pickle
import shutil
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import rclpy
from rclpy.context import Context

from dtwin_ros.engines.composed import run_graph_in_process
from dtwin_ros.engines.graph import (
    GraphRunResult,
    GraphSpec,
    RunAbortedError,
    check_roles,
    external_params_file,
    prepare,
    write_params_file,
)
from dtwin_ros.engines.launcher import ChildDiedError, ProcessGroup
from dtwin_ros.engines.request import RunRequest
from dtwin_ros.models.run import CHANNELS, DriveInputs
from dtwin_ros.nodes.contract import NODE_ROLES
from dtwin_ros.nodes.harness.status import StatusListener
from dtwin_ros.nodes.twin.warmup import compile_kernels
from dtwin_ros.params import TwinConfig, TwinModels
from dtwin_ros.rosenv import apply_ros_env_defaults

EXIT_WAIT_S = 30.0  # children exit on their own once their last messages are acknowledged
# (seconds unloaded; generous, so a busy machine does not turn a clean exit into a SIGINT)
CHILD_START_S = 10.0  # allowance for a child process to start (imports, numba cache)
REALTIME_LEAD_S = 4.0  # real time: step 0 this long after the children are started


def child_args(spec: GraphSpec, role: str, params_file: Path, models_dir: Path) -> list[str]:
    """The child's command line: standard ROS 2 arguments only, as a user would start it
    (nodes/twin/runner.py): the run's parameter file, which holds the run options too
    (graph.role_params), plus the real-time start and prebuilt models. The domain comes from
    the environment (ProcessGroup's env), not an argument."""
    args = ['--ros-args', '--params-file', str(params_file)]
    if spec.options.realtime:
        args += ['-p', f't0_ns:={spec.options.t0_ns}']
    if spec.models is not None:
        model_path = models_dir / f'{role}_model.pkl'
        model_path.write_bytes(pickle.dumps(getattr(spec.models, role)))
        args += ['-p', f'models_file:={model_path}']
    return args


class DistributedEngine:
    name = 'distributed'
    graph = True

    def run(self, request: RunRequest) -> GraphRunResult:
        """Run every node in its own process; returns the same channels as the fused engine,
        and in `nodes` each child's counters (from its /diagnostics report) and exit code. The
        drive source (or the request's trip player), the recorder and extra nodes run in this
        process. The children join the request's domain (--domain-id; the environment's when
        None).

        Raises RunAbortedError (a DtwinError, with `.partial`) naming the node that failed
        first or died; Ctrl-C raises KeyboardInterrupt with `.partial`. Either way the children
        are stopped and the partial outputs saved in the log directory (which is then kept).
        """
        apply_ros_env_defaults()
        check_roles(request.external, 'external')
        spec = prepare(request)
        log_dir = request.log_dir
        tmp = Path(tempfile.mkdtemp(prefix='dtwin_distributed_')) if log_dir is None else None
        if tmp is not None and request.keep_temp:
            print(f'dtwin: run folder (kept): {tmp}', file=sys.stderr, flush=True)
        run_dir = tmp if tmp is not None else Path(log_dir)
        run_dir.mkdir(parents=True, exist_ok=True)
        # the children's parameters, and what an external role is started with
        params_file = external_params_file(spec, request.external, run_dir) \
            or write_params_file(spec, run_dir / 'params.yaml')
        # children then load numba's cache, not compile at once
        compile_s = compile_kernels(spec.built_models())
        domain_id = request.domain_id
        context = Context()
        rclpy.init(context=context, domain_id=domain_id)
        try:
            env = None if domain_id is None else {**os.environ, 'ROS_DOMAIN_ID': str(domain_id)}
            with ProcessGroup(run_dir, env=env) as group:
                if request.realtime:
                    spec.start_at(time.monotonic_ns() + int(REALTIME_LEAD_S * 1e9))
                for role in NODE_ROLES:
                    if role not in request.external:
                        group.start(role, f'dtwin_ros.nodes.twin.{role}',
                                    child_args(spec, role, params_file, run_dir))
                # the source and recorder here wait longer than the children: these start later,
                # and a child whose readers never come must be the one to name the cause
                spec.options = replace(spec.options, startup_timeout_s=spec.options
                                       .startup_timeout_s + CHILD_START_S)

                def poll(partial: Any, listener: StatusListener) -> None:
                    try:
                        group.check()
                    except ChildDiedError as exc:
                        raise RunAbortedError(root_cause(exc, group, listener),
                                              partial()) from None

                def settle() -> bool:
                    return all(c.process.poll() is not None for c in group.children)

                try:
                    result = run_graph_in_process(
                        spec, request.drive, (), context, 'distributed', poll=poll,
                        run_timeout_s=request.run_timeout_s, progress=request.progress,
                        settle=settle, stall_timeout_s=request.stall_timeout_s,
                        source_factory=request.source_factory,
                        extra_nodes=request.extra_nodes, live=request.live,
                        external=request.external, departing=NODE_ROLES)
                except (RunAbortedError, KeyboardInterrupt) as exc:
                    partial = getattr(exc, 'partial', None)
                    if partial is not None:
                        _save_partial(run_dir, partial)
                    if tmp is not None:  # keep the logs and partial outputs for the user
                        tmp = None
                        if isinstance(exc, RunAbortedError):
                            exc.args = (f'{exc} (logs and partial outputs in {run_dir})',)
                    raise
                group.wait(EXIT_WAIT_S)
                group.check()
                for c in group.children:
                    result.nodes.setdefault(c.name, {})['exit_code'] = c.process.returncode
                result.compile_s = compile_s
                return result
        finally:
            rclpy.shutdown(context=context)
            if tmp is not None and not request.keep_temp:
                shutil.rmtree(tmp, ignore_errors=True)


DISTRIBUTED = DistributedEngine()


def run_distributed(models_or_config: TwinModels | TwinConfig | None, drive: DriveInputs,
                    dt_s: float, steps_per_rider: int, duration_s: float | None = None,
                    record_every: int = 1, **options: Any) -> GraphRunResult:
    """DISTRIBUTED.run(RunRequest(...)); `options` are RunRequest fields (log_dir, ...)."""
    return DISTRIBUTED.run(RunRequest(models_or_config, drive, dt_s, steps_per_rider,
                                      duration_s, record_every, **options))


def root_cause(died: ChildDiedError, group: ProcessGroup, listener: StatusListener) -> str:
    """Name the node that failed first: the earliest error any node reported on /diagnostics
    (nodes that starve after it report later), else the child found dead (killed, crashed)."""
    first = listener.first_failure()
    codes = ', '.join(f'{c.name} {c.process.poll()}' for c in group.children
                      if c.process.poll() not in (None, 0))
    if first is None or first.name == died.name:
        return f'distributed: {died} (exit codes: {codes})'
    return f'distributed: node {first.name} failed first: {first.message} (exit codes: {codes})'


def _save_partial(run_dir: Path, partial: GraphRunResult | None) -> None:
    if partial is None:
        return
    np.savez(run_dir / 'partial_outputs.npz', channels=partial.channels,
             names=np.array(CHANNELS))
