#!/usr/bin/env bash
# A one-node Slurm on this machine, for trying `--cluster slurm` and for CI.
#
#   ci/slurm.sh install   # apt-get install slurm-wlm munge (Debian/Ubuntu, as root)
#   ci/slurm.sh start     # write a slurm.conf for this host, start munged, slurmctld,
#                         # slurmd; wait until the node is idle; prints the state folder
#   ci/slurm.sh stop      # stop the three daemons by the pids this script recorded
#   ci/slurm.sh status    # sinfo
#
# State (config, pid files, logs, spool) lives in $PTRMGEO_SLURM_DIR (default
# /tmp/ptrmgeo-slurm). The node offers every core of this machine and 90 % of its memory.
# Exit status 0 when the node reached 'idle'; otherwise the logs are printed.
set -euo pipefail
DIR="${PTRMGEO_SLURM_DIR:-/tmp/ptrmgeo-slurm}"
CONF="$DIR/slurm.conf"
export SLURM_CONF="$CONF"

install() {
    if command -v slurmctld >/dev/null && command -v munged >/dev/null; then return 0; fi
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq
    apt-get install -y -qq slurm-wlm munge >/dev/null
}

write_conf() {
    local host cpus mem
    host="$(hostname -s)"
    # the machine's processors, not nproc's OMP_NUM_THREADS-limited count (a test process
    # that sets OMP_NUM_THREADS=1 would declare a 1-CPU node, and a 2-task job would wait)
    cpus="$(getconf _NPROCESSORS_ONLN)"
    mem="$(awk '/MemTotal/ {printf "%d", $2 / 1024 * 0.9}' /proc/meminfo)"
    mkdir -p "$DIR"/{spool/ctld,spool/d,log,run,munge}
    cat >"$CONF" <<CONF
ClusterName=ptrmgeo
SlurmctldHost=$host
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CryptoType=crypto/munge
MpiDefault=none
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
ReturnToService=2
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
SlurmctldPidFile=$DIR/run/slurmctld.pid
SlurmdPidFile=$DIR/run/slurmd.pid
SlurmctldLogFile=$DIR/log/slurmctld.log
SlurmdLogFile=$DIR/log/slurmd.log
StateSaveLocation=$DIR/spool/ctld
SlurmdSpoolDir=$DIR/spool/d
SlurmctldPort=6817
SlurmdPort=6818
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
NodeName=$host CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=debug Nodes=$host Default=YES MaxTime=INFINITE State=UP OverSubscribe=YES
CONF
    # slurmd/slurmctld read /etc/slurm/slurm.conf unless SLURM_CONF says otherwise;
    # sbatch/squeue/scancel called by dask-jobqueue inherit SLURM_CONF from the caller
}

start() {
    install
    write_conf
    local key="$DIR/munge/munge.key"
    [ -s "$key" ] || { dd if=/dev/urandom of="$key" bs=1024 count=1 status=none; chmod 400 "$key"; }
    munged --key-file="$key" --socket="$DIR/munge/munge.socket" --pid-file="$DIR/run/munged.pid" \
        --log-file="$DIR/log/munged.log" --seed-file="$DIR/munge/seed" --force
    # the Slurm daemons and clients find munged through this socket
    ln -sfn "$DIR/munge/munge.socket" "$DIR/munge.socket"
    mkdir -p /run/munge
    ln -sfn "$DIR/munge/munge.socket" /run/munge/munge.socket.2
    # -c: start from a clean state; a controller killed mid-test leaves recovered jobs
    # behind that kept the next start from answering (seen here), and this one-node
    # cluster's queue is disposable
    slurmctld -c -f "$CONF"
    slurmd -f "$CONF"
    for _ in $(seq 1 60); do
        state="$(sinfo -h -o %T 2>/dev/null | head -n1 || true)"
        if [ "$state" = "idle" ]; then
            echo "slurm: node $(hostname -s) idle (SLURM_CONF=$CONF)"
            return 0
        fi
        if [ "$state" = "down" ] || [ "$state" = "drained" ] || [ "$state" = "down*" ]; then
            scontrol update nodename="$(hostname -s)" state=resume 2>/dev/null || true
        fi
        sleep 1
    done
    echo "slurm: the node did not become idle (state '${state:-none}'); logs:" >&2
    tail -n 20 "$DIR"/log/*.log >&2 || true
    stop || true
    return 1
}

stop() {
    for name in slurmd slurmctld munged; do
        pidfile="$DIR/run/$name.pid"
        if [ -s "$pidfile" ]; then
            pid="$(cat "$pidfile")"
            if kill -0 "$pid" 2>/dev/null; then
                kill "$pid"
                for _ in $(seq 1 20); do kill -0 "$pid" 2>/dev/null || break; sleep 0.25; done
            fi
            rm -f "$pidfile"
        fi
    done
    rm -f /run/munge/munge.socket.2
}

case "${1:-}" in
    install) install ;;
    start) start ;;
    stop) stop ;;
    status) sinfo ;;
    *) echo "usage: $0 install|start|stop|status" >&2; exit 2 ;;
esac
