#!/usr/bin/env bash
# scripts/vcan-up.sh [IFACE...] -- load vcan and raise vcan0 and vcan1 (or IFACEs) as CAN FD
# interfaces (MTU 72), for kernels that have vcan. Safe to run again: what is already there is
# left as it is. rig/vcan-vm.sh runs it in its guest too.
set -euo pipefail

prog=vcan-up
ifaces=("$@")
((${#ifaces[@]})) || ifaces=(vcan0 vcan1)
sudo=()
((EUID == 0)) || sudo=(sudo)

no_vcan() {
	cat >&2 <<EOF
$prog: this kernel ($(uname -r)) has no vcan: $1.
$prog: SocketCAN tests can still run in a QEMU guest that has it:
$prog:   rig/vcan-vm.sh -- COMMAND      (once: rig/vcan-vm.sh --setup)
EOF
	exit 1
}

command -v ip >/dev/null || { echo "$prog: 'ip' not found: apt-get install iproute2" >&2; exit 1; }
# /sys/module tells whether a module is loaded or built in; modprobe only when it is neither,
# which also covers guests whose modules were loaded without a modules tree.
for m in can can_raw vcan; do
	[[ -d /sys/module/$m ]] && continue
	if ! command -v modprobe >/dev/null; then
		find "/lib/modules/$(uname -r)" -name "${m//_/[-_]}.ko*" 2>/dev/null | grep -q . ||
			no_vcan "module $m is neither loaded nor installed"
		echo "$prog: modprobe not found: apt-get install kmod" >&2
		exit 1
	fi
	"${sudo[@]}" modprobe "$m" 2>/dev/null || no_vcan "modprobe $m failed (CONFIG_CAN_VCAN unset?)"
done

for i in "${ifaces[@]}"; do
	if ! ip link show dev "$i" >/dev/null 2>&1; then
		"${sudo[@]}" ip link add dev "$i" type vcan || no_vcan "'ip link add $i type vcan' failed"
	fi
	# vcan refuses an MTU change while up; classic-only vcan (kernels before 3.6) keeps 16.
	if [[ $(<"/sys/class/net/$i/mtu") != 72 ]]; then
		"${sudo[@]}" ip link set dev "$i" down
		"${sudo[@]}" ip link set dev "$i" mtu 72 ||
			echo "$prog: $i: CAN FD not supported, staying classic CAN" >&2
	fi
	"${sudo[@]}" ip link set dev "$i" up
	echo "$prog: $i up, mtu $(<"/sys/class/net/$i/mtu")"
done
