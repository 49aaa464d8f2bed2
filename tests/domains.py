"""ROS domain IDs of the test processes: disjoint between the xdist workers of a run."""

from __future__ import annotations

import os

# The domains of this pytest process: a slot of DOMAINS_PER_SLOT consecutive IDs in
# 10..97 (Fast DDS's ports stay below the Linux ephemeral range), one per purpose.
DOMAINS_PER_SLOT = 4
SLOTS = 22
PURPOSE_FUNCTION, PURPOSE_MODULE, PURPOSE_BAGS, PURPOSE_PLAY = range(DOMAINS_PER_SLOT)


def domain_for(purpose: int) -> int:
    """The ROS_DOMAIN_ID of this pytest process for ``purpose`` (``PURPOSE_*``).

    The xdist workers of one run (``make test`` runs two) take adjacent slots after the
    run's own base, so they never share a domain; a plain run takes its slot from its
    pid, so two checkouts tested side by side rarely do. A slot holding the calling
    shell's ROS_DOMAIN_ID (a development session's) is skipped.
    """
    run_id = os.environ.get("PYTEST_XDIST_TESTRUNUID")
    worker = os.environ.get("PYTEST_XDIST_WORKER", "")
    if run_id and worker.startswith("gw"):
        base = int(run_id[:8], 16) + int(worker[2:])
    else:
        base = os.getpid()
    taken = os.environ.get("ROS_DOMAIN_ID")
    for step in range(SLOTS):
        slot = (base + step * 2) % SLOTS  # steps of 2: a neighbour worker's slot is kept
        ids = [10 + slot * DOMAINS_PER_SLOT + k for k in range(DOMAINS_PER_SLOT)]
        if taken not in {str(i) for i in ids}:
            return ids[purpose]
    return 10 + purpose
