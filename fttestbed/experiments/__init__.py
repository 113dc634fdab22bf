"""Experiments: failure-injection campaigns and the exhaustive per-instant audit of a path.

Campaigns are four modules, lowest first: :mod:`.campaign_file` (the JSONL file: header,
resume checks, torn lines), :mod:`.trials` (what a trial is and how a worker runs a chunk),
:mod:`.executors` (the ``Executor`` protocol, in-process and local-pool executors) and
:mod:`.dask_backend` (a Dask cluster), with :mod:`.campaign` on top (``CampaignSpec``,
``run_spec`` / ``run_campaign``: the lazy trial stream written in trial order).

The audit (:mod:`.audit`, :mod:`.audit_ompl`) checks a path instant by instant with OMPL,
the baseline the planner's guarantee is compared with.

Why here: both are built on the library (plans, simulation) and produce result files; nothing
below this package imports it.
"""

from __future__ import annotations

from .campaign_file import (
    CAMPAIGN_FORMAT,
    check_header,
    digest,
    FSYNC_INTERVAL_S,
    iter_records,
    LineWriter,
    make_header,
    MSG_BAD_LINE,
    MSG_EXISTS,
    MSG_HEADER_MISMATCH,
    MSG_LOCKED,
    MSG_NOT_CAMPAIGN,
    MSG_TORN,
    plan_digest,
    Scan,
    scan,
)
from .trials import (
    failed_record,
    OUTCOME_FIELDS,
    Payload,
    run_chunk,
    Trial,
)
from .executors import (
    Executor,
    InlineExecutor,
    POOL_PRELOAD,
    PoolExecutor,
)
from .campaign import (
    CampaignResult,
    CampaignSpec,
    JOINT_POOLS,
    KINEMATIC_BATCH,
    MAX_FAILURES_KEPT,
    MODES,
    MSG_NO_TOLERANT,
    MSG_POOL_DIED,
    POOL_BATCH,
    run_campaign,
    run_spec,
    summarize,
    trial_failure,
    WINDOW_PER_SLOT,
)
from .dask_backend import (
    connect,
    CONNECT_TIMEOUT_S,
    dashboard_available,
    DaskExecutor,
    MSG_CONNECT,
    MSG_LOST,
    start_local_cluster,
)
from .audit import (
    audit,
    DEFAULT_PLANNER,
    DEFAULT_TIME_LIMIT,
    parse_joints,
)
from .audit_result import (
    AUDIT_FORMAT,
    AuditResult,
    STATUSES,
)
from .audit_paths import (
    check_path,
    configs_at,
    instants_of,
    load_path,
    path_digest,
    PATH_POSE_TOL,
)
from .audit_targets import (
    goal_targets,
)

__all__ = [
    "CAMPAIGN_FORMAT",
    "check_header",
    "digest",
    "FSYNC_INTERVAL_S",
    "iter_records",
    "LineWriter",
    "make_header",
    "MSG_BAD_LINE",
    "MSG_EXISTS",
    "MSG_HEADER_MISMATCH",
    "MSG_LOCKED",
    "MSG_NOT_CAMPAIGN",
    "MSG_TORN",
    "plan_digest",
    "Scan",
    "scan",
    "CampaignResult",
    "CampaignSpec",
    "run_spec",
    "Executor",
    "failed_record",
    "InlineExecutor",
    "JOINT_POOLS",
    "KINEMATIC_BATCH",
    "MAX_FAILURES_KEPT",
    "MODES",
    "MSG_NO_TOLERANT",
    "MSG_POOL_DIED",
    "OUTCOME_FIELDS",
    "Payload",
    "POOL_BATCH",
    "POOL_PRELOAD",
    "PoolExecutor",
    "run_campaign",
    "run_chunk",
    "summarize",
    "Trial",
    "trial_failure",
    "WINDOW_PER_SLOT",
    "connect",
    "CONNECT_TIMEOUT_S",
    "dashboard_available",
    "DaskExecutor",
    "MSG_CONNECT",
    "MSG_LOST",
    "start_local_cluster",
    "audit",
    "AUDIT_FORMAT",
    "AuditResult",
    "check_path",
    "configs_at",
    "DEFAULT_PLANNER",
    "DEFAULT_TIME_LIMIT",
    "goal_targets",
    "instants_of",
    "load_path",
    "parse_joints",
    "path_digest",
    "PATH_POSE_TOL",
    "STATUSES",
]
