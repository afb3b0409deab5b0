"""The fault matrix, produced in CI: every fault of the list (docs/SAFETY.md) injected into the
control experiment (realtime, the default layout — one process per node for the rows that kill
a node of the stack — recorded), one row each, run once (no retry), measured from the bag
(spas_control.tools.fault_matrix, spas_control.analysis.faults). The table is printed; every row
must be green: the expected protective-stop cause (or an orderly stop for SIGINT/SIGTERM), no
stop before the fault, every arm applying zero within one cycle of its detection, 0 non-finite
commands, and a readable bag that holds every message the recorder received.

Each row would go red without its reaction: without the monitor's burst rule the NaN/Inf/spike
rows end with no stop (the compensator only rejects); without liveness the kill/drop/freeze rows
have no stop and arms move on; without the bridge applying the stop an arm keeps its last
command; without the recorder's metadata (`spas.received`) no bag counts as complete.
"""

import json
import sys

from spas_control.tools.fault_matrix import ROWS, run_matrix


def test_the_fault_matrix_is_green(tmp_path, capsys):
    def say(line):
        with capsys.disabled():
            print(line, flush=True)

    results, text = run_matrix(tmp_path / "fault_matrix", say=say)
    with capsys.disabled():
        print("\nFault matrix, exp4 realtime, fault at 2.0 s:\n")
        print(text, flush=True)
        sys.stdout.flush()
    assert len(results) == len(ROWS) == 14
    red = {spec.name: bad for spec, _row, _code, bad in results if bad}
    assert red == {}, json.dumps(red, indent=1)
