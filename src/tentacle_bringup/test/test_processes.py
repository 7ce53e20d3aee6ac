"""graph: the ROS domain allocator keeps concurrent runs apart, inside ROS's valid range."""

import subprocess
import sys

from tentacle_bringup import DOMAIN_IDS, free_domain_id

TAKE = ("from tentacle_bringup import free_domain_id; import sys, time; print(free_domain_id(), "
        "flush=True); time.sleep(3)")


def test_a_process_keeps_one_domain_and_concurrent_processes_get_others():
    mine = free_domain_id()
    assert mine == free_domain_id() and mine in DOMAIN_IDS
    others = [subprocess.Popen([sys.executable, "-c", TAKE], stdout=subprocess.PIPE,
                               text=True) for _ in range(3)]
    try:
        taken = [int(p.stdout.readline()) for p in others]
    finally:
        for p in others:
            p.kill()
            p.wait()
    assert len({mine, *taken}) == 4 and all(d in DOMAIN_IDS for d in taken)
