#!/usr/bin/env bash
# A one-node Slurm on this machine, from Debian's packages (slurmctld, slurmd, slurm-client and
# munge), for trying a grid's job array without a cluster. Run as root.
#   scripts/slurm-local.sh start   install what is missing, start munged, slurmctld and slurmd,
#                                  and wait until the node is idle
#   scripts/slurm-local.sh stop    stop the daemons that `start` started, by their PIDs
set -euo pipefail

pids=/run/iterdiayn-slurm
conf=/etc/slurm/slurm.conf

start() {
    if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null || ! command -v sbatch >/dev/null; then
        apt-get update -qq
        # The packages' own service start-up is not wanted: the daemons are started below.
        printf '#!/bin/sh\nexit 101\n' > /usr/sbin/policy-rc.d
        chmod +x /usr/sbin/policy-rc.d
        DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends slurmctld slurmd slurm-client munge >/dev/null
        rm -f /usr/sbin/policy-rc.d
    fi
    local host cpus
    host=$(hostname -s)
    cpus=$(nproc)
    mkdir -p /etc/slurm /var/spool/slurmctld /var/spool/slurmd /var/log/slurm "$pids"
    cat > "$conf" <<EOF
ClusterName=local
SlurmctldHost=$host
SlurmUser=root
AuthType=auth/munge
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
StateSaveLocation=/var/spool/slurmctld
SlurmdSpoolDir=/var/spool/slurmd
SlurmctldLogFile=/var/log/slurm/slurmctld.log
SlurmdLogFile=/var/log/slurm/slurmd.log
SlurmctldPidFile=$pids/slurmctld.pid
SlurmdPidFile=$pids/slurmd.pid
ReturnToService=2
NodeName=$host CPUs=$cpus State=UNKNOWN
PartitionName=main Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF
    # munge: its key, its folders owned by its user, then the daemon as that user.
    mkdir -p /run/munge /var/lib/munge /var/log/munge /etc/munge
    if [ ! -s /etc/munge/munge.key ]; then
        dd if=/dev/urandom of=/etc/munge/munge.key bs=1024 count=1 status=none
    fi
    chown munge:munge /etc/munge/munge.key /run/munge /var/lib/munge /var/log/munge
    chmod 400 /etc/munge/munge.key
    if [ ! -s /run/munge/munged.pid ] || ! kill -0 "$(cat /run/munge/munged.pid)" 2>/dev/null; then
        runuser -u munge -- /usr/sbin/munged
        cp /run/munge/munged.pid "$pids/munged.pid"
    fi
    slurmctld
    slurmd
    # The node is up when sinfo shows it idle.
    local waited=0
    until sinfo -h -o '%T' 2>/dev/null | grep -q '^idle'; do
        if [ "$waited" -ge 60 ]; then
            echo "slurm-local: the node did not come up in 60 s; see /var/log/slurm/" >&2
            sinfo >&2 || true
            exit 1
        fi
        sleep 1
        waited=$((waited + 1))
    done
    echo "slurm-local: node $host idle with $cpus CPUs (partition main)" >&2
}

stop() {
    local name pid waited
    for name in slurmd slurmctld munged; do
        if [ -s "$pids/$name.pid" ]; then
            pid=$(cat "$pids/$name.pid")
            kill "$pid" 2>/dev/null || true
            waited=0
            while kill -0 "$pid" 2>/dev/null && [ "$waited" -lt 100 ]; do
                sleep 0.1
                waited=$((waited + 1))
            done
            rm -f "$pids/$name.pid"
        fi
    done
}

case "${1:-}" in
    start) start ;;
    stop) stop ;;
    *)
        echo "usage: $0 start|stop" >&2
        exit 2
        ;;
esac
