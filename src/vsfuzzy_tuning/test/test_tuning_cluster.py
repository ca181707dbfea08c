"""
One study across machines on a real database: a private PostgreSQL server, two tuner hosts.

The server runs in network namespace A (its own port and socket folder, fsync off, trust auth:
a throwaway server of this test); one ``tune`` command runs in A, another in B, both against
``postgresql://postgres@A:PORT/tune``.  The study must hold exactly the asked number of complete
trials, none running, none twice; and one seeded single-worker study gives the same best on the
database as on a journal file.
"""

import json
import subprocess
import sys
import textwrap

import pytest

pytestmark = pytest.mark.e2e


@pytest.fixture
def cluster(pg):
    """Return the private server's two hosts and its database URL."""
    return pg.hosts, pg.url


@pytest.fixture
def tune(tune_command):
    def start(prefix, tmp_path, name, *args):
        command = tune_command(tmp_path / name, *args, prefix=prefix)
        return subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)

    return start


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
        'commands': [t.user_attrs['worker']['command'] for t in done],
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


# Whether the study exists, read with plain SQL: an Optuna storage opened here would create the
# schema itself, racing the tune command that is creating it ("relation studies already exists").
EXISTS = textwrap.dedent("""
    import sys
    import psycopg2
    try:
        with psycopg2.connect(sys.argv[1], connect_timeout=5) as db, db.cursor() as cur:
            cur.execute('SELECT 1 FROM studies WHERE study_name = %s', (sys.argv[2],))
            sys.exit(0 if cur.fetchone() else 1)
    except psycopg2.Error:
        sys.exit(1)  # no server yet, or no schema yet
""")


def wait_for_study(prefix, storage, name, first, timeout=120.0) -> None:
    """Wait until ``first`` (a tune command) has created the study (schema and study row)."""
    import time

    deadline = time.monotonic() + timeout
    while True:
        res = subprocess.run(
            [*prefix, sys.executable, '-c', EXISTS, storage, name],
            capture_output=True,
            text=True,
            timeout=60,
        )
        if res.returncode == 0:
            return
        assert first.poll() is None, first.communicate()[1]
        assert time.monotonic() < deadline, res.stderr
        time.sleep(0.2)


def test_two_hosts_share_one_study_on_postgresql_exactly(cluster, tune, tmp_path):
    hosts, url = cluster
    n = 12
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
        if k == 0:  # the first one creates the schema and the study
            wait_for_study(hosts.b.prefix, url, 'cluster', workers[0])
    outputs = [w.communicate(timeout=600) for w in workers]
    for w, (out, err) in zip(workers, outputs):
        assert w.returncode == 0, err
    study = read_study(hosts.b.prefix, url, 'cluster')
    states = study['states']
    assert states.count('COMPLETE') == n and 'RUNNING' not in states, states
    assert len(study['numbers']) == len(set(study['numbers']))  # nothing twice
    params = [json.dumps(p, sort_keys=True) for p in study['params']]
    assert len(params) == len(set(params))  # no point evaluated twice
    # Both hosts ran trials: the study is really shared (each trial names the tune command whose
    # worker ran it; `ip netns exec` execs the command, so its pid is the Popen's).
    ran = {pid: study['commands'].count(pid) for pid in (w.pid for w in workers)}
    assert all(count >= 1 for count in ran.values()) and sum(ran.values()) == n, ran


def test_the_database_and_the_journal_give_the_same_best_for_one_seed(cluster, tune, tmp_path):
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


@pytest.mark.parametrize('kill', ['stop -m immediate', 'SIGKILL to the postmaster'])
def test_a_server_killed_mid_study_is_one_line_and_the_same_command_then_completes_it(
    pg, tune_command, processes, stderr_lines, tmp_path, kill
):
    """
    The issue's bounds: ``tune`` exits 1 within 30 s of the kill, with one line naming the storage.

    The same command, the server started again, completes exactly N trials, none RUNNING, within
    120 s (N = 16 PID trials: about 25 s at a load of 6 on two cores).
    """
    import time

    n = 16
    command = tune_command(
        tmp_path / 'out',
        '--trials',
        str(n),
        '--storage',
        pg.url,
        '--study-name',
        'killed',
        prefix=pg.hosts.a.prefix,
        jobs=2,
    )
    run = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        states: list = []
        while states.count('COMPLETE') < 2:
            assert time.monotonic() < deadline and run.poll() is None, run.stderr.read()
            time.sleep(0.5)
            try:
                states = read_study(pg.hosts.b.prefix, pg.url, 'killed')['states']
            except AssertionError:
                states = []  # the study not made yet
        workers = [c for p in processes.children(run.pid) for c in processes.children(p[0])]
        workers += processes.children(run.pid)
        t_kill = time.monotonic()
        if kill == 'stop -m immediate':
            pg.stop_immediately()
        else:
            pg.kill_postmaster()
        _, err = run.communicate(timeout=60)
        exit_s = time.monotonic() - t_kill
        gone_s = processes.wait_gone(workers, timeout=5.0)
    finally:
        if run.poll() is None:
            run.kill()
    print(f'{kill}: tune exited {exit_s:.1f} s after the kill, workers gone {gone_s:.1f} s later')
    assert run.returncode == 1 and exit_s <= 30.0, err
    assert 'Traceback' not in err, err
    lines = stderr_lines(err)
    assert len(lines) == 1 and lines[0].startswith(f'error: storage {pg.url} failed'), err
    pg.start()
    t0 = time.monotonic()
    again = subprocess.run(command, capture_output=True, text=True, timeout=150)
    resume_s = time.monotonic() - t0
    print(f'{kill}: the resume took {resume_s:.1f} s; {again.stderr.splitlines()[:2]}')
    assert again.returncode == 0 and resume_s <= 120.0, again.stderr
    states = read_study(pg.hosts.b.prefix, pg.url, 'killed')['states']
    assert states.count('COMPLETE') == n and 'RUNNING' not in states, states
