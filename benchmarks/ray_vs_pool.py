"""The quick preset on Ray against the local process pool: wall and CPU time, one run each.

Runs ``logo pipeline --preset PRESET`` twice from scratch, in fresh output directories: with
the default process pool (``--executor local``) and with ``--executor ray`` (a local Ray
cluster that the pipeline starts, with as many job slots as the preset's workers). Wall time
is the command's; CPU time is the sum over the command's whole process tree (the pipeline,
its pool workers or the Ray processes and workers, the ROS nodes of the realtime stages),
sampled every second with psutil. The target is Ray within 1.1 x the pool's wall time.
Writes benchmarks/results/ray_vs_pool.json and prints a table.

    OMP_NUM_THREADS=1 python benchmarks/ray_vs_pool.py [--preset quick] [--work /tmp/ray_vs_pool]
"""
import argparse
import json
import os
import platform
import random
import shutil
import subprocess
import sys
import time
from typing import Dict, List

from logo_agent.core.fileio import write_text
import psutil

HERE = os.path.dirname(os.path.abspath(__file__))


def measure(cmd: List[str], env: Dict[str, str], log: str) -> Dict[str, float]:
    """Run ``cmd``; return its wall time and the CPU time of its process tree.

    Its output goes to the file ``log``: a pipe nobody reads while it runs fills up with the
    progress bars and blocks the pipeline.
    """
    cpu: Dict[int, float] = {}
    t0 = time.monotonic()
    stream = open(log, 'w', encoding='utf-8')
    proc = subprocess.Popen(cmd, env=env, stdout=stream, stderr=subprocess.STDOUT, text=True)
    root = psutil.Process(proc.pid)
    while proc.poll() is None:
        try:
            tree = [root] + root.children(recursive=True)
        except psutil.NoSuchProcess:
            break
        for p in tree:
            try:
                t = p.cpu_times()
                cpu[p.pid] = max(cpu.get(p.pid, 0.0), t.user + t.system)
            except psutil.Error:
                pass
        time.sleep(1.0)
    wall = time.monotonic() - t0
    stream.close()
    with open(log, encoding='utf-8') as f:
        out = f.read()
    if proc.returncode != 0:
        raise SystemExit(f'{" ".join(cmd)} failed ({proc.returncode}):\n{out[-3000:]}')
    # The last sample of each process misses at most its last second.
    return {'wall_seconds': round(wall, 1), 'cpu_seconds': round(sum(cpu.values()), 1),
            'processes': len(cpu), 'summary': json.loads(out.strip().splitlines()[-1])}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--preset', default='quick')
    parser.add_argument('--work', default='/tmp/ray_vs_pool')
    parser.add_argument('--out', default=os.path.join(HERE, 'results', 'ray_vs_pool.json'))
    args = parser.parse_args()
    env = dict(os.environ, OMP_NUM_THREADS='1', RAY_USAGE_STATS_ENABLED='0')
    # The network rule: ROS discovery on loopback, a domain of its own.
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    env.setdefault('ROS_DOMAIN_ID', str(random.randint(1, 100)))
    rows = {}
    for executor in ('local', 'ray'):
        out = os.path.join(args.work, executor)
        shutil.rmtree(out, ignore_errors=True)
        cmd = [sys.executable, '-m', 'logo_agent.cli', 'pipeline', '--preset', args.preset,
               '--out', out, '--executor', executor]
        if executor == 'ray':
            cmd += ['--workers', '2']   # the pool's slots, on a cluster of this machine
        os.makedirs(args.work, exist_ok=True)
        rows[executor] = measure(cmd, env, os.path.join(args.work, f'{executor}.log'))
        print(json.dumps({executor: rows[executor]}), flush=True)
    result = {
        'machine': f'{platform.node()} {os.cpu_count()} cores',
        'command': f'OMP_NUM_THREADS=1 python benchmarks/ray_vs_pool.py --preset {args.preset}',
        'preset': args.preset, 'local': rows['local'], 'ray': rows['ray'],
        'wall_ratio': round(rows['ray']['wall_seconds'] / rows['local']['wall_seconds'], 3),
        'cpu_ratio': round(rows['ray']['cpu_seconds'] / rows['local']['cpu_seconds'], 3),
        'target_wall_ratio': 1.1,
    }
    write_text(args.out, json.dumps(result, indent=1) + '\n')
    print('| executor | wall [s] | CPU [s] |\n|---|---|---|')
    for executor in ('local', 'ray'):
        print(f"| {executor} | {rows[executor]['wall_seconds']} | "
              f"{rows[executor]['cpu_seconds']} |")
    print(f"ray / local: wall {result['wall_ratio']}, CPU {result['cpu_ratio']}")
    return 0


if __name__ == '__main__':
    sys.exit(main())
