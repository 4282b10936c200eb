#!/usr/bin/env bash
# A throw-away single-node Slurm cluster on localhost, for the sweep tests and for trying
# `touchdown sweep slurm` on one machine.
#
#   scripts/slurm.sh up DIR     starts munged (unless one already answers), slurmctld and slurmd
#                               with their configuration, state and logs in DIR; returns once the
#                               node is idle; the PIDs it started are in DIR/pids
#   scripts/slurm.sh down DIR   stops exactly the PIDs listed in DIR/pids (never by name)
#
# Clients (sbatch, squeue, sinfo, scontrol) find the cluster with SLURM_CONF=DIR/slurm.conf,
# which `up` prints as its last line. Needs root and Debian's slurmctld, slurmd, slurm-client
# and munge (scripts/setup.sh installs them). No cgroups, no systemd: proctrack/linuxproc,
# task/none. Environment: SLURMCTLD_PORT [6817], SLURMD_PORT [6818], SLURM_NODE_TIMEOUT_S [60].
set -euo pipefail

usage() { echo "usage: $0 up|down DIR" >&2; exit 2; }
[[ $# == 2 ]] || usage
action=$1
dir=$2
[[ $action != up ]] || mkdir -p "$dir"
[[ ! -d $dir ]] || dir=$(cd "$dir" && pwd) # slurm.conf needs absolute paths
ctld_port=${SLURMCTLD_PORT:-6817}
slurmd_port=${SLURMD_PORT:-6818}
node_timeout_s=${SLURM_NODE_TIMEOUT_S:-60}

say() { echo "slurm.sh: $*" >&2; }

# A PID that exists and is not a zombie (a daemon whose parent has exited is reaped late).
running() {
	[[ -n $1 ]] && kill -0 "$1" 2>/dev/null &&
		[[ $(ps -o stat= -p "$1" 2>/dev/null | cut -c1) != Z ]]
}

# Waits up to $1 seconds for every PID in the rest of the arguments to end.
await_exit() {
	local deadline=$((SECONDS + $1)) pid busy
	shift
	while :; do
		busy=0
		for pid in "$@"; do running "$pid" && busy=1; done
		((busy == 0)) && return 0
		((SECONDS >= deadline)) && return 1
		sleep 0.2
	done
}

down() {
	local pids_file=$dir/pids name pid slurm_pids=() munged_pid=""
	[[ -f $pids_file ]] || { say "nothing to stop: no $pids_file"; return 0; }
	while read -r name pid; do
		case $name in
		munged) munged_pid=$pid ;;
		*) slurm_pids+=("$pid") ;;
		esac
	done <"$pids_file"
	if ((${#slurm_pids[@]})); then
		# slurmctld stops itself and the slurmd on request; signals only if that does not work.
		SLURM_CONF=$dir/slurm.conf scontrol shutdown >/dev/null 2>&1 || true
		if ! await_exit 15 "${slurm_pids[@]}"; then
			for pid in "${slurm_pids[@]}"; do running "$pid" && kill -TERM "$pid" 2>/dev/null || true; done
			if ! await_exit 5 "${slurm_pids[@]}"; then
				for pid in "${slurm_pids[@]}"; do running "$pid" && kill -KILL "$pid" 2>/dev/null || true; done
			fi
		fi
	fi
	if [[ -n $munged_pid ]] && running "$munged_pid"; then
		kill -TERM "$munged_pid" 2>/dev/null || true
		await_exit 5 "$munged_pid" || kill -KILL "$munged_pid" 2>/dev/null || true
	fi
	rm -f "$pids_file"
	say "stopped: ${slurm_pids[*]:-} ${munged_pid:+munged $munged_pid}"
}

fail_up() {
	say "FAILED: $*"
	for f in "$dir"/log/*; do
		[[ -s $f ]] && { echo "----- $f" >&2; tail -n 30 "$f" >&2; }
	done
	down
	exit 1
}

up() {
	[[ $(id -u) == 0 ]] || { say "must run as root (slurmd launches the jobs)"; exit 2; }
	local tool
	for tool in slurmctld slurmd sbatch scontrol sinfo munged munge unmunge; do
		command -v "$tool" >/dev/null || [[ -x /usr/sbin/$tool ]] ||
			{ say "$tool not found: run scripts/setup.sh"; exit 2; }
	done
	[[ ! -s $dir/pids ]] || { say "$dir/pids exists: a cluster from $dir is up (run: $0 down $dir)"; exit 2; }
	local port
	for port in "$ctld_port" "$slurmd_port"; do
		if (exec 3<>"/dev/tcp/127.0.0.1/$port") 2>/dev/null; then
			say "port $port is taken (another slurmctld or slurmd?); set SLURMCTLD_PORT/SLURMD_PORT"
			exit 1
		fi
	done
	rm -rf "$dir/ctld" "$dir/spool" "$dir/log"
	mkdir -p "$dir/ctld" "$dir/spool" "$dir/log"
	: >"$dir/pids"

	# MUNGE authenticates every Slurm message. One munged serves the machine (its socket is
	# /run/munge); an already running one is used and left alone.
	if munge -n 2>/dev/null | unmunge >/dev/null 2>&1; then
		say "munged already running: used, not stopped later"
	else
		install -d -m 0755 -o munge -g munge /run/munge
		install -d -m 0700 -o munge -g munge /var/lib/munge /var/log/munge
		if [[ ! -s /etc/munge/munge.key ]]; then
			install -d -m 0700 -o munge -g munge /etc/munge
			runuser -u munge -- mungekey --create --keyfile=/etc/munge/munge.key
		fi
		rm -f /run/munge/munged.pid
		runuser -u munge -- /usr/sbin/munged </dev/null >"$dir/log/munged.out" 2>&1 || fail_up "munged did not start"
		echo "munged $(cat /run/munge/munged.pid)" >>"$dir/pids"
		local i
		for i in $(seq 50); do
			munge -n 2>/dev/null | unmunge >/dev/null 2>&1 && break
			sleep 0.1
		done
		munge -n | unmunge >/dev/null || fail_up "munge -n | unmunge fails"
	fi

	# The node as slurmd detects it, with 90% of its memory (more than slurmd finds drains the
	# node), addressed as 127.0.0.1 so that an unresolvable hostname cannot stall the jobs.
	local host hardware memory_mb
	host=$(hostname -s)
	hardware=$(slurmd -C | head -n 1 | sed 's/^NodeName=[^ ]* *//')
	memory_mb=$(sed -n 's/.*RealMemory=\([0-9]*\).*/\1/p' <<<"$hardware")
	hardware=$(sed "s/RealMemory=[0-9]*/RealMemory=$((memory_mb * 9 / 10))/" <<<"$hardware")
	cat >"$dir/slurm.conf" <<-EOF
		# Written by touchdown's scripts/slurm.sh: one node on localhost, for tests.
		ClusterName=touchdown-test
		SlurmctldHost=localhost
		SlurmctldPort=$ctld_port
		SlurmdPort=$slurmd_port
		SlurmUser=root
		SlurmdUser=root
		AuthType=auth/munge
		CredType=cred/munge
		StateSaveLocation=$dir/ctld
		SlurmdSpoolDir=$dir/spool
		SlurmctldPidFile=$dir/slurmctld.pid
		SlurmdPidFile=$dir/slurmd.pid
		SlurmctldLogFile=$dir/log/slurmctld.log
		SlurmdLogFile=$dir/log/slurmd.log
		ProctrackType=proctrack/linuxproc
		TaskPlugin=task/none
		JobAcctGatherType=jobacct_gather/none
		AccountingStorageType=accounting_storage/none
		JobCompType=jobcomp/none
		SelectType=select/cons_tres
		SelectTypeParameters=CR_Core
		SchedulerType=sched/backfill
		SchedulerParameters=batch_sched_delay=0
		MpiDefault=none
		MailProg=/bin/true
		ReturnToService=2
		NodeName=$host NodeAddr=127.0.0.1 NodeHostname=$host $hardware State=UNKNOWN
		PartitionName=debug Nodes=ALL Default=YES MaxTime=INFINITE State=UP
	EOF

	# In the foreground (-D) so that $! is the daemon itself; -c: no saved state.
	/usr/sbin/slurmctld -D -c -f "$dir/slurm.conf" </dev/null >"$dir/log/slurmctld.out" 2>&1 &
	echo "slurmctld $!" >>"$dir/pids"
	local ctld_pid=$!
	/usr/sbin/slurmd -D -f "$dir/slurm.conf" </dev/null >"$dir/log/slurmd.out" 2>&1 &
	echo "slurmd $!" >>"$dir/pids"
	local slurmd_pid=$!

	local state="" deadline=$((SECONDS + node_timeout_s))
	while ((SECONDS < deadline)); do
		running "$ctld_pid" || fail_up "slurmctld exited"
		running "$slurmd_pid" || fail_up "slurmd exited"
		state=$(SLURM_CONF=$dir/slurm.conf sinfo -h -N -n "$host" -o '%T' 2>/dev/null || true)
		[[ $state == idle ]] && break
		sleep 0.2
	done
	[[ $state == idle ]] || fail_up "node $host not idle after ${node_timeout_s} s (state '$state')"
	say "up: slurmctld $ctld_pid, slurmd $slurmd_pid, node $host idle"
	echo "export SLURM_CONF=$dir/slurm.conf"
}

case $action in
up) up ;;
down) down ;;
*) usage ;;
esac
