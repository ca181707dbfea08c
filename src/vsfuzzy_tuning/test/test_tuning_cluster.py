"""
One study across machines on a real database: a private PostgreSQL server, two tuner hosts.

The server runs in network namespace A (its own port and socket folder, fsync off, trust auth:
a throwaway server of this test); one ``tune`` command runs in A, another in B, both against
``postgresql://postgres@A:PORT/tune``.  The study must hold exactly the asked number of complete
trials, none running, none twice; and one seeded single-worker study gives the same best on the
database as on a journal file.
"""

import glob
import json
import os
from pathlib import Path
import shutil
import subprocess
import sys
import textwrap

import pytest
from vsfuzzy_experiments.netns import namespaces_available, TwoHosts
from vsfuzzy_ros.processes import executable_path

pytestmark = pytest.mark.e2e

PORT = 55432


def postgres_bin() -> Path:
    found = sorted(glob.glob('/usr/lib/postgresql/*/bin/initdb'))
    assert found, 'PostgreSQL is not installed (scripts/setup installs it as root)'
    return Path(found[-1]).parent


@pytest.fixture
def cluster(tmp_path):
    why = namespaces_available()
    if why:
        pytest.skip(why)  # network namespaces and a server of our own need root
    import tempfile

    bin_dir = postgres_bin()
    # The server runs as the postgres user: its folders must not be under pytest's (owner-only)
    # temporary folders.
    base = Path(tempfile.mkdtemp(prefix='vsfuzzy-pg-'))
    os.chmod(base, 0o755)
    data, sockets = base / 'data', base / 'sockets'
    for folder in (data, sockets):
        folder.mkdir()
        shutil.chown(folder, 'postgres', 'postgres')
    log = sockets / 'server.log'  # a folder the postgres user owns

    def as_postgres(*cmd, prefix=()):
        res = subprocess.run(
            [*prefix, 'runuser', '-u', 'postgres', '--', *cmd],
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert res.returncode == 0, res.stderr + res.stdout
        return res.stdout

    as_postgres(str(bin_dir / 'initdb'), '-D', str(data), '--auth=trust', '-U', 'postgres')
    with open(data / 'pg_hba.conf', 'a') as hba:  # the two test hosts' addresses
        hba.write('host all all 10.231.0.0/16 trust\n')
    with TwoHosts(tag=f'pg{os.getpid() % 10000}') as hosts:
        options = (
            f"-c listen_addresses='{hosts.a.address}' -p {PORT} -k {sockets} -c fsync=off "
            '-c full_page_writes=off -c synchronous_commit=off'
        )
        as_postgres(
            str(bin_dir / 'pg_ctl'),
            '-D',
            str(data),
            '-o',
            options,
            '-l',
            str(log),
            '-w',
            'start',
            prefix=hosts.a.prefix,
        )
        try:
            as_postgres(
                str(bin_dir / 'createdb'),
                '-h',
                str(sockets),
                '-p',
                str(PORT),
                'tune',
                prefix=hosts.a.prefix,
            )
            yield hosts, f'postgresql://postgres@{hosts.a.address}:{PORT}/tune'
        finally:
            subprocess.run(
                [
                    *hosts.a.prefix,
                    'runuser',
                    '-u',
                    'postgres',
                    '--',
                    str(bin_dir / 'pg_ctl'),
                    '-D',
                    str(data),
                    '-m',
                    'immediate',
                    'stop',
                ],
                capture_output=True,
                timeout=60,
            )
            shutil.rmtree(base, ignore_errors=True)


def tune(prefix, tmp_path, name, *args):
    command = [
        *prefix,
        str(executable_path('vsfuzzy_tuning', 'tune')),
        '--law',
        'pid',
        '--jobs',
        '1',
        '--no-robust',
        '--no-report',
        '--out',
        str(tmp_path / name),
        *args,
    ]
    return subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


# Reads a study from inside a namespace (the root namespace has no route to the hosts).
READ = textwrap.dedent("""
    import json, sys
    import optuna
    from vsfuzzy_tuning.tuner import storage_for
    study = optuna.load_study(study_name=sys.argv[2], storage=storage_for(sys.argv[1]))
    done = [t for t in study.trials if t.state.name == 'COMPLETE']
    best = min(done, key=lambda t: t.value) if done else None  # feasible or not
    print(json.dumps({
        'states': [t.state.name for t in study.trials],
        'numbers': [t.number for t in study.trials],
        'params': [t.params for t in study.trials if t.state.name == 'COMPLETE'],
        'best': None if best is None else [best.value, best.params],
    }))
""")


def read_study(prefix, storage, name) -> dict:
    res = subprocess.run(
        [*prefix, sys.executable, '-c', READ, storage, name],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert res.returncode == 0, res.stderr
    return json.loads(res.stdout)


def test_two_hosts_share_one_study_on_postgresql_exactly(cluster, tmp_path):
    hosts, url = cluster
    n = 12
    import time

    workers = []
    for k, host in enumerate((hosts.a, hosts.b)):
        workers.append(
            tune(
                host.prefix,
                tmp_path,
                f'host{k}',
                '--trials',
                str(n),
                '--seed',
                str(k + 1),
                '--storage',
                url,
                '--study-name',
                'cluster',
            )
        )
        time.sleep(2.0)  # the first one creates the schema and the study
    outputs = [w.communicate(timeout=600) for w in workers]
    for w, (out, err) in zip(workers, outputs):
        assert w.returncode == 0, err
    study = read_study(hosts.b.prefix, url, 'cluster')
    states = study['states']
    assert states.count('COMPLETE') == n and 'RUNNING' not in states, states
    assert len(study['numbers']) == len(set(study['numbers']))  # nothing twice
    params = [json.dumps(p, sort_keys=True) for p in study['params']]
    assert len(params) == len(set(params))  # no point evaluated twice
    # Both hosts ran trials: the study is really shared.
    for out, err in outputs:
        assert 'best trial' in out


def test_the_database_and_the_journal_give_the_same_best_for_one_seed(cluster, tmp_path):
    hosts, url = cluster
    journal = tmp_path / 'study.journal'
    runs = [
        tune(
            hosts.a.prefix,
            tmp_path,
            'db',
            '--trials',
            '6',
            '--seed',
            '7',
            '--storage',
            url,
            '--study-name',
            'same',
        ),
        tune(
            (),
            tmp_path,
            'journal',
            '--trials',
            '6',
            '--seed',
            '7',
            '--storage',
            str(journal),
            '--study-name',
            'same',
        ),
    ]
    for r in runs:
        _, err = r.communicate(timeout=600)
        # 1: none of 6 trials met the budget (no params file then); the studies are compared.
        assert r.returncode in (0, 1) and '6 trials in' in err, err
    on_db = read_study(hosts.a.prefix, url, 'same')['best']
    on_journal = read_study((), str(journal), 'same')['best']
    assert on_db == on_journal and on_db is not None
