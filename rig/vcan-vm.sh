#!/usr/bin/env bash
# rig/vcan-vm.sh -- run a command in a throw-away QEMU guest whose kernel has vcan.
#
#   rig/vcan-vm.sh [--timeout S] [--mem MB] [-w DIR]... -- COMMAND [ARGS...]
#   rig/vcan-vm.sh --setup
#
# For kernels built without CAN (no vcan module to load). The guest boots Debian's stock kernel
# with the host's / as its root (read-only 9p under a RAM overlay), so host-built binaries run
# as they are. COMMAND runs as root with vcan0 and vcan1 up (CAN FD, MTU 72), in the same
# working directory, shared read-write like every -w DIR, with the host's environment plus
# TOUCHDOWN_VCAN_VM=1. Its stdout and stderr stream to ours and its exit code is ours;
# 124 = --timeout hit, 125 = the VM failed (its console log is kept and its path printed).
# Last line on stderr: the guest's boot time and the run's wall time.
#
# --setup installs qemu-system-x86 and busybox-static if missing and builds the cached kernel,
# modules and initramfs, then boots once to check; a run does the same when the cache is missing.
# As a cargo runner (one guest per test binary):
#   CARGO_TARGET_X86_64_UNKNOWN_LINUX_GNU_RUNNER="$PWD/rig/vcan-vm.sh --" cargo test
# Knobs: TOUCHDOWN_VCAN_VM_CACHE (cache dir), TOUCHDOWN_VCAN_VM_ACCEL (auto|kvm|tcg),
# TOUCHDOWN_VCAN_VM_SMP (vCPUs, default: host CPUs).
set -euo pipefail

prog=vcan-vm
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd -P)
die() { echo "$prog: $*" >&2; exit 125; }
usage() { sed -n '4,5s/^#  //p' "$0" >&2; exit 125; }

timeout_s=0 mem=2048 setup=0 shares=()
while (($#)); do
	case $1 in
	--) shift; break ;;
	--setup) setup=1; shift ;;
	--timeout) [[ ${2:-} =~ ^[0-9]+$ ]] || usage; timeout_s=$2; shift 2 ;;
	--mem) [[ ${2:-} =~ ^[0-9]+$ ]] || usage; mem=$2; shift 2 ;;
	-w) [[ -d ${2:-} ]] || die "-w: '${2:-}' is not a directory"; shares+=("$(cd "$2" && pwd -P)"); shift 2 ;;
	-h | --help) sed -n '2,/^set -euo/{/^set -euo/d;s/^# \{0,1\}//;p}' "$0"; exit 0 ;;
	*) usage ;;
	esac
done
((setup || $#)) || usage
# cargo's runner variable is inherited by the guest; a nested call just runs the command.
if [[ ${TOUCHDOWN_VCAN_VM:-} == 1 ]]; then ((setup)) && exit 0; exec "$@"; fi

cache=${TOUCHDOWN_VCAN_VM_CACHE:-${XDG_CACHE_HOME:-$HOME/.cache}/touchdown-vcan-vm}
vcan_up=$here/../scripts/vcan-up.sh
[[ -r $vcan_up ]] || die "missing $vcan_up"
vcan_up=$(cd "${vcan_up%/*}" && pwd -P)/vcan-up.sh
sudo=()
((EUID == 0)) || sudo=(sudo)

# Root modules; their dependencies are read from each .ko's modinfo, so the list survives
# kernel updates that split or merge helpers.
modules=(virtio_pci virtio_console virtio-rng 9pnet_virtio 9p overlay
	can-raw can-bcm can-gw can-isotp can-j1939 vcan vxcan)

install_packages() {
	local p missing=()
	for p in qemu-system-x86 busybox-static; do
		dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q 'ok installed' || missing+=("$p")
	done
	((${#missing[@]})) || return 0
	echo "$prog: installing ${missing[*]} (log: $cache/apt.log)" >&2
	{ "${sudo[@]}" apt-get update && "${sudo[@]}" env DEBIAN_FRONTEND=noninteractive \
		apt-get install -y --no-install-recommends "${missing[@]}"; } >"$cache/apt.log" 2>&1 ||
		{ tail -n 20 "$cache/apt.log" >&2; die "installing ${missing[*]} failed"; }
}

# The kernel package and its version, from apt. apt-cache takes about a second here, so the
# answer is remembered until apt's lists change.
resolve_kernel() {
	local stamp pkg ver
	stamp=$(stat -c %Y /var/lib/apt/lists 2>/dev/null || echo 0)
	if [[ -r $cache/resolved ]] && read -r s pkg ver <"$cache/resolved" && [[ $s == "$stamp" ]]; then
		echo "$pkg $ver"; return
	fi
	pkg=$(apt-cache depends linux-image-amd64 2>/dev/null | awk '$1 == "Depends:" && $2 ~ /^linux-image-[0-9]/ {print $2; exit}')
	if [[ -z $pkg ]]; then
		"${sudo[@]}" apt-get update -qq >&2 || die "apt-get update failed"
		stamp=$(stat -c %Y /var/lib/apt/lists)
		pkg=$(apt-cache depends linux-image-amd64 | awk '$1 == "Depends:" && $2 ~ /^linux-image-[0-9]/ {print $2; exit}')
		[[ -n $pkg ]] || die "apt knows no linux-image-amd64"
	fi
	ver=$(apt-cache show --no-all-versions "$pkg" | sed -n 's/^Version: //p')
	echo "$stamp $pkg $ver" >"$cache/resolved"
	echo "$pkg $ver"
}

# Uncompressed ELF vmlinux from a bzImage: QEMU boots it through its PVH entry, skipping the
# real-mode setup and the in-guest decompression, which under TCG take ~2 s of each boot.
extract_vmlinux() {
	local bz=$1 out=$2 sects off len start
	sects=$(od -An -tu1 -j $((0x1f1)) -N1 "$bz" | tr -d ' ')
	read -r off len < <(od -An -tu4 -j $((0x248)) -N8 "$bz")
	start=$(((sects + 1) * 512 + off))
	tail -c +$((start + 1)) "$bz" | head -c "$len" >"$out.z"
	case $(od -An -tx1 -N4 "$out.z" | tr -d ' ') in
	# The build appends the uncompressed size to xz and zstd payloads.
	fd377a58) xz -dc --single-stream <"$out.z" >"$out" ;;
	28b52ffd) head -c $((len - 4)) "$out.z" | zstd -dcq >"$out" ;;
	*) false ;;
	esac 2>/dev/null || rm -f "$out"
	rm -f "$out.z"
	[[ -s $out && $(od -An -tx1 -N4 "$out" | tr -d ' ') == 7f454c46 ]]
}

# Builds $kdir: vmlinuz (+ vmlinux), initrd.img. Runs in a subshell so its trap cleans up.
build_kernel() (
	local pkg=$1 tmp deb mdir m f d queue=() seen=" "
	tmp=$(mktemp -d "$cache/build.XXXXXX")
	trap 'rm -rf "$tmp"' EXIT
	echo "$prog: building guest kernel $pkg in $kdir" >&2
	# _apt cannot write to our temp dir; apt then downloads as root with a warning.
	(cd "$tmp" && apt-get download -qq "$pkg" 2>/dev/null) || die "apt-get download $pkg failed"
	deb=$(echo "$tmp"/*.deb)
	mkdir "$tmp/x" "$tmp/ir"
	dpkg-deb --fsys-tarfile "$deb" | tar -x -C "$tmp/x" --wildcards './boot/vmlinuz-*' \
		'./lib/modules/*/modules.builtin' './lib/modules/*/kernel/drivers/virtio/*' \
		'./lib/modules/*/kernel/drivers/char/*' './lib/modules/*/kernel/net/9p/*' \
		'./lib/modules/*/kernel/fs/*' './lib/modules/*/kernel/net/can/*' \
		'./lib/modules/*/kernel/drivers/net/can/*' || die "cannot unpack $deb"
	mdir=$(echo "$tmp"/x/lib/modules/*)
	# Depth-first over dependencies so /modules/order lists each module after what it needs.
	visit() {
		local m=${1//_/-} f dep
		[[ $seen == *" $m "* ]] && return
		seen+="$m "
		f=$(find "$mdir/kernel" -regex ".*/${m//-/[-_]}\.ko\(\.[a-z]+\)?" -print -quit)
		if [[ -z $f ]]; then
			grep -q "/${m//-/[-_]}\.ko" "$mdir/modules.builtin" || die "$pkg has no module $m"
			return
		fi
		case $f in
		*.xz) xz -dc "$f" ;; *.zst) zstd -dcq "$f" ;; *.gz) gzip -dc "$f" ;; *) cat "$f" ;;
		esac >"$tmp/ir/$m.ko"
		for dep in $(tr '\0' '\n' <"$tmp/ir/$m.ko" | sed -n 's/^depends=//p' | tr , ' '); do
			visit "$dep"
		done
		queue+=("$m")
	}
	for m in "${modules[@]}"; do visit "$m"; done
	mkdir -p "$tmp/ir/root"/{bin,dev,proc,sys,modules}
	mv "$tmp"/ir/*.ko "$tmp/ir/root/modules/"
	printf '%s\n' "${queue[@]}" >"$tmp/ir/root/modules/order"
	cp /bin/busybox "$tmp/ir/root/bin/"
	install -m 755 "$here/vcan-vm-init" "$tmp/ir/root/init"
	(cd "$tmp/ir/root" && find . | busybox cpio -o -H newc 2>/dev/null | gzip -1) >"$tmp/initrd.img"
	for f in "$tmp"/x/boot/vmlinuz-*; do cp "$f" "$tmp/vmlinuz"; done
	extract_vmlinux "$tmp/vmlinuz" "$tmp/vmlinux" || rm -f "$tmp/vmlinux"
	d=$kdir.new
	rm -rf "$d" && mkdir "$d"
	mv "$tmp"/vmlinuz "$tmp"/initrd.img "$d/"
	[[ ! -s $tmp/vmlinux ]] || mv "$tmp/vmlinux" "$d/"
	rm -rf "$kdir" && mv "$d" "$kdir"
)

# Keyed by kernel package, version and the init/module list, so any of them changing rebuilds.
prepare() {
	mkdir -p "$cache"
	exec 9>"$cache/.lock"
	flock 9
	install_packages
	local pkg ver key
	pkg=$(resolve_kernel)
	ver=${pkg#* } pkg=${pkg%% *}
	key=$({ echo "${modules[*]}"; cat "$here/vcan-vm-init"; } | md5sum | cut -c1-8)
	kdir=$cache/${pkg}_${ver}_$key
	if [[ ! -s $kdir/initrd.img ]]; then
		build_kernel "$pkg"
		find "$cache" -mindepth 1 -maxdepth 1 -type d -name 'linux-image-*' ! -path "$kdir" -exec rm -rf {} +
		# The PVH vmlinux is an optimisation: drop it if this QEMU cannot boot it.
		if [[ -s $kdir/vmlinux ]] && ! run true >/dev/null 2>&1; then
			echo "$prog: PVH boot failed, using the bzImage" >&2
			rm -f "$kdir/vmlinux"
		fi
		((setup)) && { run true >/dev/null || die "test boot failed"; }
	elif ((setup)); then
		run true >/dev/null || die "test boot failed"
	fi
	exec 9>&-
}

# /dev/kvm here may be PVM, which hangs on a stock kernel: only hardware KVM counts.
accel_args() {
	local a=${TOUCHDOWN_VCAN_VM_ACCEL:-auto}
	if [[ $a == auto ]]; then
		a=tcg
		[[ -r /dev/kvm && -w /dev/kvm && ! -d /sys/module/kvm_pvm ]] &&
			grep -qwE 'vmx|svm' /proc/cpuinfo && a=kvm
	fi
	case $a in
	kvm) echo "-accel kvm -cpu host" ;;
	tcg) echo "-accel tcg,thread=multi -cpu max" ;;
	*) die "TOUCHDOWN_VCAN_VM_ACCEL must be auto, kvm or tcg" ;;
	esac
}

# Boots one guest for "$@"; prints timing; returns the command's exit code.
run() {
	local state ctl kimg i=0 d rc qrc t0 t1 boot='?' qpid
	state=$(mktemp -d "${TMPDIR:-/tmp}/vcan-vm.XXXXXX")
	ctl=$state/ctl
	mkdir "$ctl"
	local cwd
	cwd=$(pwd -P)
	# shellcheck disable=SC2054  # commas belong to QEMU's option syntax
	local fs=(-fsdev "local,id=hostroot,path=/,security_model=none,readonly=on,multidevs=remap"
		-device virtio-9p-pci,fsdev=hostroot,mount_tag=hostroot
		-fsdev "local,id=ctl,path=$ctl,security_model=none" -device virtio-9p-pci,fsdev=ctl,mount_tag=ctl)
	: >"$ctl/shares"
	while read -r d; do
		[[ -n $d && $d != / ]] || continue
		[[ $d != *$'\n'* ]] || die "cannot share a path with a newline"
		fs+=(-fsdev "local,id=rw$i,path=${d//,/,,},security_model=none" -device "virtio-9p-pci,fsdev=rw$i,mount_tag=rw$i")
		echo "rw$i $d" >>"$ctl/shares"
		i=$((i + 1))
	done < <(printf '%s\n' "$cwd" "${shares[@]}" | sort -u)
	# The guest's bash restores our environment from NUL-separated pairs (values may hold anything).
	env -0 | grep -zvE '^(PWD|OLDPWD|SHLVL|_|BASH_FUNC_[^=]*)=' >"$ctl/env" || true
	{
		# shellcheck disable=SC2016  # expanded by the guest's bash
		echo 'while IFS= read -r -d "" kv; do export "$kv" 2>/dev/null; done </run/vcan-vm/env'
		echo 'export TOUCHDOWN_VCAN_VM=1'
		printf 'bash %q >/dev/console 2>&1 || exit 125\n' "$vcan_up"
		echo ': >/run/vcan-vm/ready'
		printf 'cd -- %q || exit 125\nexec' "$cwd"
		printf ' %q' "$@"
		echo
	} >"$ctl/cmd.sh"
	kimg=$kdir/vmlinuz
	[[ -s $kdir/vmlinux ]] && kimg=$kdir/vmlinux
	# shellcheck disable=SC2207  # word splitting of fixed option strings is intended
	local accel=($(accel_args))
	# QEMU writes the command's output to pipes opened through /proc, which works whatever our
	# stdout and stderr are (tty, file, pipe, socket).
	local cats=()
	exec 3> >(exec cat)
	cats+=($!)
	exec 4> >(exec cat >&2)
	cats+=($!)
	local tmo=()
	((timeout_s)) && tmo=(timeout -k 5 "$timeout_s")
	t0=$(date +%s%N)
	"${tmo[@]}" qemu-system-x86_64 -nodefaults -no-user-config -display none -no-reboot \
		"${accel[@]}" -smp "${TOUCHDOWN_VCAN_VM_SMP:-$(nproc)}" -m "$mem" \
		-kernel "$kimg" -initrd "$kdir/initrd.img" \
		-append "console=ttyS0 quiet loglevel=4 panic=-1 rdinit=/init random.trust_cpu=on" \
		-serial "file:$state/console.log" -nic none -device virtio-rng-pci \
		-device virtio-serial-pci \
		-chardev file,id=out,path=/proc/self/fd/3,append=on -device virtserialport,chardev=out,name=stdout \
		-chardev file,id=err,path=/proc/self/fd/4,append=on -device virtserialport,chardev=err,name=stderr \
		"${fs[@]}" </dev/null 2>"$state/qemu.log" &
	qpid=$!
	exec 3>&- 4>&-
	trap 'kill "$qpid" 2>/dev/null; rm -rf "$state"; exit 130' INT TERM
	qrc=0
	wait "$qpid" || qrc=$?
	trap - INT TERM
	t1=$(date +%s%N)
	wait "${cats[@]}" 2>/dev/null || true # let the output drain before our last line
	if [[ -s $ctl/rc ]]; then
		rc=$(<"$ctl/rc")
	elif ((timeout_s)) && ((qrc == 124 || qrc == 137)); then
		rc=124
		echo "$prog: timed out after ${timeout_s}s" >&2
	else
		rc=125
	fi
	[[ -e $ctl/ready ]] && boot=$(awk -v a="$(date -r "$ctl/ready" +%s%N)" -v b="$t0" 'BEGIN {printf "%.1f", (a - b) / 1e9}')
	if ((rc == 125)); then
		echo "$prog: VM failed (qemu exit $qrc); console log: $state/console.log" >&2
		sed 's/^/  qemu: /' "$state/qemu.log" >&2
		tail -n 15 "$state/console.log" | sed 's/^/  /' >&2
	else
		rm -rf "$state"
	fi
	echo "$prog: boot ${boot} s, wall $(awk -v a="$t1" -v b="$t0" 'BEGIN {printf "%.1f", (a - b) / 1e9}') s, exit $rc" >&2
	return "$rc"
}

prepare
((setup)) && { echo "$prog: ready ($kdir)" >&2; exit 0; }
rc=0
run "$@" || rc=$?
exit "$rc"
