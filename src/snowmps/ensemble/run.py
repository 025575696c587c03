"""Running an ensemble's members as Dask tasks, on a local cluster or an existing one.

One task per member: it runs the member's scenario into ``OUT/members/ID/`` with
:func:`run_scenario`, the function behind ``snowmps run``. The local and
the remote cluster differ only in how the :class:`distributed.Client` is made; submission,
progress, failure handling and records are the same code.

* Skip rule: a member whose folder holds a ``summary.json`` with status "finished" and a
  ``final_state.npz`` is complete and not run again; any other member folder (a failed or
  interrupted run) is cleared and run afresh.
* Threads: one simulation at a time per worker process (a process-wide lock, so that a worker
  with several Dask threads does not run simulations side by side), with numba threads per
  simulation = cores of the worker's machine // worker processes on it. Results are bitwise
  reproducible at a given numba thread count; the count used is recorded per member.
* Failures: a member that raises is recorded with its error (``ensemble.json``, and
  ``members.csv`` after aggregation) and the others go on; so does a member whose worker died.
* Workers write into ``OUT`` themselves: on a remote cluster it must be a path that the
  workers see (a shared file system), as must the data files.
"""

from __future__ import annotations

import json
import os
import shutil
import sys
import threading
import time
import uuid
from pathlib import Path

from ..output.atomic import read_json, write_text
from ..output.record import scenario_toml
from .expand import Member, Plan

_ONE_AT_A_TIME = threading.Lock()
_HOW_IT_RAN = ("threads", "worker", "steps", "wall_seconds")  # kept in member.json


def cores() -> int:
    """CPU cores this process may use (the affinity mask, not the machine's total)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def member_complete(folder: Path) -> bool:
    try:
        summary = read_json(folder / "summary.json")
    except ValueError:
        return False
    return summary.get("status") == "finished" and (folder / "final_state.npz").is_file()


def _one_line(e: BaseException) -> str:
    return f"{type(e).__name__}: {' '.join(str(e).split())}"


def _worker_address() -> str:
    try:
        from distributed import get_worker

        return get_worker().address
    except (ImportError, ValueError):  # called outside a Dask worker
        return ""


def run_scenario(sc, base_dir: Path | None, out: Path, *, progress: bool = False,
                 **options) -> dict:
    """Build and run the scenario ``sc`` into ``out``: what ``snowmps run FILE`` does, so that a
    member's results are those of ``snowmps run`` on the member's scenario file (same case,
    same Simulation options, same outputs), bit for bit at the same numba thread count.
    ``options`` are Simulation's keyword arguments. Returns the summary (``summary.json``)."""
    from ..scenario.build import build_case
    from ..simulation import Simulation

    return Simulation(build_case(sc, base_dir), out, progress=progress, **options).run()


def run_member(scenario: dict, folder: str, threads) -> dict:
    """The Dask task: run one member's scenario into ``folder``. Never raises for a failed
    run: the error comes back in the result, so that one member cannot stop the ensemble.
    ``threads``: numba threads, or {host: threads} for a cluster of several machines."""
    import numba

    from ..scenario.load import parse_scenario

    with _ONE_AT_A_TIME:
        worker = _worker_address()
        if isinstance(threads, dict):
            from distributed.comm import get_address_host

            threads = threads.get(get_address_host(worker), 1) if worker else 1
        # numba cannot go above the pool size it started with (NUMBA_NUM_THREADS)
        numba.set_num_threads(max(1, min(int(threads), numba.config.NUMBA_NUM_THREADS)))
        used = numba.get_num_threads()
        t0 = time.perf_counter()
        try:
            sc = parse_scenario(scenario, f"{folder}/scenario.toml")
            _clear_outputs(Path(folder))  # nothing of an earlier attempt on this worker
            # the member's data paths are absolute (expand.py): no base folder needed
            summary = run_scenario(sc, None, Path(folder),
                                   command=["snowmps", "run", f"{folder}/scenario.toml"])
        except Exception as e:  # noqa: BLE001 - any failure is the member's result
            return dict(status="failed", error=_one_line(e), threads=used, worker=worker,
                        wall_seconds=time.perf_counter() - t0)
        result = dict(status="finished", error="", threads=used, worker=worker,
                      steps=summary["steps"], wall_seconds=time.perf_counter() - t0)
        _note(Path(folder), result)
        return result


def _clear_outputs(folder: Path) -> None:
    """Remove run outputs, keeping what prepare_member wrote."""
    for p in folder.iterdir():
        if p.name in ("scenario.toml", "member.json"):
            continue
        shutil.rmtree(p) if p.is_dir() else p.unlink()


def _member_json(folder: Path) -> dict:
    try:
        return read_json(folder / "member.json")
    except ValueError:  # missing or damaged
        return {}


def _note(folder: Path, result: dict) -> None:
    """Add how the member ran to its member.json: a later run that skips it reports that."""
    info = _member_json(folder)
    info.update({k: result[k] for k in _HOW_IT_RAN})
    write_text(folder / "member.json", json.dumps(info, indent=2))


def _earlier(folder: Path) -> dict:
    """How a complete member ran, from its member.json."""
    info = _member_json(folder)
    return {k: info[k] for k in _HOW_IT_RAN if k in info}


def prepare_member(member: Member, folder: Path, plan: Plan) -> None:
    """A clean member folder with the member's scenario file and parameters."""
    if folder.exists():
        shutil.rmtree(folder)  # an incomplete earlier attempt: nothing of it is kept
    folder.mkdir(parents=True)
    write_text(folder / "scenario.toml", scenario_toml(
        member.scenario_data(), header=f"member {member.index} of ensemble {plan.spec.name} "
        f"({plan.source.resolve()}): {member.label()}\nrun alone, bit for bit with the numba "
        f"threads of member.json: NUMBA_NUM_THREADS=N snowmps run {folder}/scenario.toml"))
    write_text(folder / "member.json", json.dumps(
        dict(id=member.id, index=member.index, ensemble=plan.spec.name,
             parameters=member.parameters), indent=2))


def _record(plan: Plan, out: Path, members: list[dict], cluster: dict, status: str) -> dict:
    import dask
    import distributed

    from ..output.record import versions

    counts = {k: sum(m["status"] == k for m in members)
              for k in ("finished", "skipped", "failed", "pending")}
    rec = dict(name=plan.spec.name, description=plan.spec.description,
               file=str(plan.source.resolve()), base=str(plan.base_path.resolve()),
               status=status, parameters=plan.parameters, shape=plan.shape,
               thresholds=plan.spec.thresholds.model_dump(), cluster=cluster, counts=counts,
               members=members, versions=dict(versions(), dask=dask.__version__,
                                                       distributed=distributed.__version__))
    write_text(out / "ensemble.json", json.dumps(rec, indent=2, default=float))
    return rec


def _host_threads(client) -> dict:
    """numba threads per machine of a cluster: its cores // its worker processes."""
    from distributed.comm import get_address_host

    procs: dict = {}
    for addr in client.scheduler_info()["workers"]:
        host = get_address_host(addr)
        procs[host] = procs.get(host, 0) + 1
    host_cores = {get_address_host(a): n for a, n in client.run(cores).items()}
    return {h: max(1, host_cores.get(h, 1) // n) for h, n in procs.items()}


def _connect(scheduler: str | None, workers: int | None, n_tasks: int,
             threads: int | None = None):
    """(client, cluster or None, description)."""
    import dask
    from distributed import Client, LocalCluster

    if scheduler is None:
        fit = max(1, cores() // (threads or 1))  # workers x threads <= cores
        n = workers or max(1, min(fit, n_tasks))
        if n * (threads or 1) > cores():
            print(f"snowmps: warning: {n} workers x {threads or 1} threads is more than the "
                  f"{cores()} cores", file=sys.stderr)
        from ..scenario.resources import available_memory

        # one process per simulation: numba and pyamg hold the GIL-free work, and a crash
        # takes one member down, not the ensemble. Each member's memory check sees its share
        # of the machine; the nanny does not kill (memory_limit 0) and a crashed member is
        # not retried into a half-written folder (allowed-failures 0).
        share = available_memory() / n / 2 ** 20
        dask.config.set({"distributed.scheduler.allowed-failures": 0})
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                               dashboard_address=None, memory_limit=0,
                               env={"SNOWMPS_MEMORY_LIMIT_MIB": f"{share:.0f}"})
        return Client(cluster), cluster, dict(scheduler="local", workers=n)
    try:
        client = Client(scheduler, timeout="20s")
    except (OSError, TimeoutError) as e:
        raise ConnectionError(f"cannot connect to the Dask scheduler at {scheduler}: "
                              f"{' '.join(str(e).split())}") from None
    return client, None, dict(scheduler=scheduler,
                              workers=len(client.scheduler_info()["workers"]))


def run_ensemble(plan: Plan, out: str | Path, *, scheduler: str | None = None,
                 workers: int | None = None, threads: int | None = None,
                 log=None, poll_seconds: float = 1.0) -> dict:
    """Run the members of ``plan`` that are not complete in ``out``; returns the ensemble
    record (also written to ``out/ensemble.json``). ``scheduler``: the address of an existing
    Dask scheduler; else a local cluster of ``workers`` processes (default: one per core,
    at most one per member to run). ``threads``: numba threads per simulation (default:
    cores // worker processes). ``log``: a function taking a progress line (default: stderr).
    """
    if log is None:
        def log(line):
            print(line, file=sys.stderr, flush=True)
    out = Path(out).resolve()
    (out / "members").mkdir(parents=True, exist_ok=True)
    records, todo = [], []
    for m in plan.members:
        folder = out / "members" / m.id
        done = member_complete(folder)
        records.append(dict(index=m.index, id=m.id, parameters=m.parameters,
                            status="skipped" if done else "pending", error="",
                            folder=str(folder), **(_earlier(folder) if done else {})))
        if not done:
            todo.append(m)
    name, total = plan.spec.name, len(plan.members)
    skipped = total - len(todo)
    log(f"ensemble {name}: {total} members, {skipped} complete (skipped), {len(todo)} to run")
    if not todo:
        return _record(plan, out, records, dict(scheduler=None, workers=0), "finished")

    client, cluster, info = _connect(scheduler, workers, len(todo), threads)
    try:
        if threads is not None:
            info["threads"] = per = int(threads)
        elif scheduler is None:
            info["threads"] = per = max(1, cores() // info["workers"])
        else:
            per = _host_threads(client)
            info["threads"] = per or "1 (no workers yet)"
        log(f"ensemble {name}: {info['scheduler']} cluster, {info['workers']} workers, "
            f"numba threads per member: {info['threads']}")
        _record(plan, out, records, info, "running")
        run = uuid.uuid4().hex[:8]  # keys unique per invocation: a shared scheduler may hold
        futures = {}                # an earlier run's task of the same member
        for m in todo:
            folder = out / "members" / m.id
            try:  # a member that cannot even be set up fails alone
                prepare_member(m, folder, plan)
                f = client.submit(run_member, m.scenario_data(), str(folder), per,
                                  key=f"snowmps-member-{m.id}-{run}", pure=False)
            except Exception as e:  # noqa: BLE001 - recorded as the member's failure
                records[m.index].update(status="failed", error=_one_line(e))
                log(f"member {m.index} ({m.id}) failed before it ran: {_one_line(e)}")
                continue
            futures[f] = records[m.index]
        _wait(client, futures, plan, out, records, info, log, poll_seconds)
    except KeyboardInterrupt:
        # the cluster goes down with the client; unfinished members run again next time
        _record(plan, out, records, info, "interrupted")
        raise
    except Exception as e:
        _record(plan, out, records, info, f"failed: {_one_line(e)}")
        raise
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    return _record(plan, out, records, info, "finished")


def _wait(client, futures, plan, out, records, info, log, poll_seconds) -> None:
    from distributed import wait

    pending, last = set(futures), None
    while pending:
        try:
            done, pending = wait(pending, timeout=poll_seconds, return_when="FIRST_COMPLETED")
        except TimeoutError:
            done = set()
        for f in done:
            rec = futures[f]
            if f.status == "finished":
                rec.update(f.result())
            else:  # the task itself failed: its worker died, or it was cancelled
                try:
                    err = _one_line(f.exception())
                except Exception as e:  # noqa: BLE001 - a cancelled future has no exception
                    err = _one_line(e)
                rec.update(status="failed", error=err)
            if rec["status"] == "failed":
                log(f"  member {rec['index']} ({rec['id']}) failed: {rec['error']}")
        if done:
            _record(plan, out, records, info, "running")
        keys = {f.key for f in pending}
        try:  # tasks on a worker; one each runs (the lock), the rest wait there
            processing = client.processing()
            busy = sum(k in keys for ks in processing.values() for k in ks)
            running = min(busy, len(processing), len(pending))
        except Exception:  # noqa: BLE001 - progress is best effort
            running = 0
        n = {k: sum(r["status"] == k for r in records) for k in ("finished", "skipped",
                                                                    "failed")}
        line = (f"  {n['finished'] + n['skipped']}/{len(records)} done ({n['skipped']} "
                f"skipped), {running} running, {n['failed']} failed, "
                f"{len(pending) - running} queued")
        if line != last:
            log(line)
            last = line
