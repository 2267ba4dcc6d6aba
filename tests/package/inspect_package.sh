#!/usr/bin/env bash
# Inspects the Debian packages built by cmake/Packaging.cmake for one architecture
# (docs/cross.md). Every check prints one line; any failed check makes the exit status 1.
# Usage: inspect_package.sh ARCH PACKAGE_DIR SOURCE_DIR
#   ARCH: aarch64 | armhf; PACKAGE_DIR holds assistd_*.deb and ebike-plugin-sdk_*.deb
# (or, for inspect_rejects_bad.sh, broken copies of them).
set -uo pipefail
arch=${1:?usage: inspect_package.sh ARCH PACKAGE_DIR SOURCE_DIR}
pkgdir=${2:?usage: inspect_package.sh ARCH PACKAGE_DIR SOURCE_DIR}
src=${3:?usage: inspect_package.sh ARCH PACKAGE_DIR SOURCE_DIR}
case "$arch" in
  aarch64) deb_arch=arm64; elf_machine=AArch64 ;;
  armhf) deb_arch=armhf; elf_machine=ARM ;;
  *) echo "inspect_package: unknown ARCH $arch" >&2; exit 2 ;;
esac
failures=0
pass() { echo "ok   $*"; }
fail() { echo "FAIL $*"; failures=$((failures + 1)); }
check() {  # check DESCRIPTION COMMAND...: passes when the command succeeds
  local what=$1; shift
  if "$@" >/dev/null 2>&1; then pass "$what"; else fail "$what"; fi
}

shopt -s nullglob
debs=("$pkgdir"/assistd_*_"$deb_arch".deb)
sdks=("$pkgdir"/ebike-plugin-sdk_*_all.deb)
[ ${#debs[@]} -eq 1 ] || { fail "exactly one assistd_*_$deb_arch.deb in $pkgdir (found ${#debs[@]})"; exit 1; }
[ ${#sdks[@]} -eq 1 ] || { fail "exactly one ebike-plugin-sdk_*_all.deb in $pkgdir (found ${#sdks[@]})"; exit 1; }
deb=${debs[0]}
sdk=${sdks[0]}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
field() { dpkg-deb -f "$1" "$2"; }

# GIVEN the assistd package WHEN its control fields are read THEN it is the arch's assistd, of the
# project's version, with a Depends line naming every shared library its binaries need
version=$(sed -n 's/^project(ebike_assist VERSION \([0-9.]*\).*/\1/p' "$src/CMakeLists.txt")
check "assistd: Package is assistd" test "$(field "$deb" Package)" = assistd
check "assistd: Architecture is $deb_arch" test "$(field "$deb" Architecture)" = "$deb_arch"
check "assistd: Version is the project's ($version)" test "$(field "$deb" Version)" = "$version"
depends=$(field "$deb" Depends)
echo "     Depends: $depends"

# GIVEN the control archive WHEN unpacked THEN conffiles lists the configuration and the
# maintainer scripts exist, are executable, create the system user and never start the motor
dpkg-deb -e "$deb" "$work/control"
check "conffiles lists /etc/assistd/assistd.toml" grep -qx /etc/assistd/assistd.toml "$work/control/conffiles"
for script in postinst prerm postrm; do
  check "maintainer script $script is executable" test -x "$work/control/$script"
  check "maintainer script $script passes sh -n" sh -n "$work/control/$script"
done
check "postinst creates the user with systemd-sysusers" grep -q 'systemd-sysusers assistd.conf' "$work/control/postinst"
check "postinst falls back to adduser --system" grep -q 'adduser --system' "$work/control/postinst"
check "postinst does not enable or start the service" \
  bash -c "! grep -v '^[[:space:]]*#' '$work/control/postinst' | grep -Eq 'systemctl (enable|start)|deb-systemd-invoke start'"
check "prerm stops the service on remove" grep -q 'systemctl stop assistd.service' "$work/control/prerm"

# GIVEN the data archive WHEN listed THEN it holds the daemon, the client, every built-in plugin,
# the configuration, the unit, sysusers.d, tmpfiles.d and udev files, all root-owned, nothing
# outside /usr and /etc
dpkg-deb -c "$deb" >"$work/list"
dpkg-deb -x "$deb" "$work/root"
expected=(./usr/sbin/assistd ./usr/bin/assistctl ./etc/assistd/assistd.toml
  ./usr/lib/systemd/system/assistd.service ./usr/lib/sysusers.d/assistd.conf
  ./usr/lib/tmpfiles.d/assistd.conf ./usr/lib/udev/rules.d/60-assistd-devices.rules
  ./usr/share/doc/ebike/daemon.md)
# The list lives beside the plugins' fixed halves (plugins/builtin/fixed/CMakeLists.txt).
laws=$(sed -n 's/^set(EBIKE_BUILTIN_LAWS \([^$].*\))$/\1/p' "$src/plugins/builtin/fixed/CMakeLists.txt")
[ -n "$laws" ] || fail "no law list (set(EBIKE_BUILTIN_LAWS ...)) in plugins/builtin/fixed/CMakeLists.txt"
for law in $laws noassist; do expected+=("./usr/lib/ebike/plugins/libebike_strategy_$law.so"); done
for path in "${expected[@]}"; do
  check "contains $path" test -f "$work/root/${path#./}"
done
check "no file outside ./usr and ./etc" bash -c "! awk '{print \$6}' '$work/list' | grep -Ev '^\./(usr|etc)(/|\$)|^\./\$'"
check "every entry owned by root/root" bash -c "! awk '{print \$2}' '$work/list' | grep -vx root/root"
check "plugin directory is not group/other writable (the plugin host refuses it)" \
  bash -c "! awk '\$6 ~ /^\.\/usr\/lib\/ebike\/plugins/ {print \$1}' '$work/list' | grep -E '^.....w|^........w'"
check "packaged assistd.toml is service/assistd/assistd.toml" cmp "$work/root/etc/assistd/assistd.toml" "$src/service/assistd/assistd.toml"
check "packaged unit is service/systemd/assistd.service" cmp "$work/root/usr/lib/systemd/system/assistd.service" "$src/service/systemd/assistd.service"

# GIVEN the unit WHEN its paths are read THEN the binary, the configuration and the plugin
# directory it names are in the package, and its User= is the user sysusers.d creates
unit=$work/root/usr/lib/systemd/system/assistd.service
exec_start=$(sed -n 's/^ExecStart=//p' "$unit")
binary=${exec_start%% *}
config=$(sed -n 's/.*--config \([^ ]*\).*/\1/p' <<<"$exec_start")
check "unit ExecStart binary $binary is packaged" test -x "$work/root$binary"
check "unit --config $config is packaged" test -f "$work/root$config"
plugin_dir=$(sed -n 's/^plugin_dir = "\([^"]*\)".*/\1/p' "$work/root/etc/assistd/assistd.toml")
check "config plugin_dir $plugin_dir is packaged" test -d "$work/root$plugin_dir"
check "unit ReadOnlyPaths names the plugin directory" grep -q "^ReadOnlyPaths=.*$plugin_dir" "$unit"
user=$(sed -n 's/^User=//p' "$unit")
check "sysusers.d creates the unit's User=$user" grep -Eq "^u $user " "$work/root/usr/lib/sysusers.d/assistd.conf"

# GIVEN every ELF file WHEN its headers are read THEN it is for this machine (and hard-float on
# armhf), and each shared library it needs is provided by a Depends entry whose minimum version
# covers the newest GLIBC_/GLIBCXX_ symbol version it references
declare -A provider=([libc.so.6]=libc6 [libm.so.6]=libc6 [libstdc++.so.6]=libstdc++6
  [libgcc_s.so.1]=libgcc-s1 [libsystemd.so.0]=libsystemd0 [ld-linux-aarch64.so.1]=libc6
  [ld-linux-armhf.so.3]=libc6)
# GLIBCXX_3.4.N: the GCC release that introduced it (libstdc++ ABI policy): 3.4.30 = GCC 12.
declare -A glibcxx_gcc=([28]=10 [29]=11 [30]=12 [31]=13)
dep_entry() {  # dep_entry PACKAGE: its entry of Depends ("libc6 (>= 2.34)"), status 1 if none
  local entry
  local IFS=','
  for entry in $depends; do
    entry=${entry# }
    if [ "${entry%% *}" = "$1" ]; then printf '%s\n' "$entry"; return 0; fi
  done
  return 1
}
dep_min() {  # dep_min PACKAGE: V of "PACKAGE (>= V)" in Depends, empty if unversioned or absent
  dep_entry "$1" | sed -n 's/.*(>= \([^)]*\)).*/\1/p'
}
max_glibc=0.0
max_glibcxx=0
elf_count=0
while IFS= read -r -d '' file; do
  head -c 4 "$file" | grep -q $'\x7fELF' || continue
  elf_count=$((elf_count + 1))
  rel=${file#"$work/root"}
  machine=$(readelf -h "$file" | sed -n 's/^ *Machine: *//p')
  case "$machine" in
    *"$elf_machine"*) ;;
    *) fail "$rel: ELF machine '$machine' is not $elf_machine" ;;
  esac
  if [ "$arch" = armhf ] && ! readelf -A "$file" | grep -q 'Tag_ABI_VFP_args: VFP registers'; then
    fail "$rel: not hard-float (Tag_ABI_VFP_args)"
  fi
  while read -r lib; do
    pkg=${provider[$lib]:-}
    if [ -z "$pkg" ]; then
      fail "$rel needs $lib, which no known Depends entry provides"
    elif ! dep_entry "$pkg" >/dev/null; then
      fail "$rel needs $lib but Depends lacks $pkg"
    fi
  done < <(readelf -d "$file" | sed -n 's/.*(NEEDED).*\[\(.*\)\]/\1/p')
  while read -r v; do
    if [ "$(printf '%s\n%s\n' "$max_glibc" "$v" | sort -V | tail -1)" = "$v" ]; then max_glibc=$v; fi
  done < <(readelf -V "$file" | grep -o 'GLIBC_[0-9.]*' | sed 's/GLIBC_//' | sort -u)
  while read -r v; do
    [ "$v" -gt "$max_glibcxx" ] && max_glibcxx=$v
  done < <(readelf -V "$file" | grep -o 'GLIBCXX_3\.4\.[0-9]*' | sed 's/GLIBCXX_3\.4\.//' | sort -u)
done < <(find "$work/root" -type f -print0)
check "ELF files found ($elf_count)" test "$elf_count" -ge 3
libc_min=$(dep_min libc6)
check "libc6 (>= $libc_min) covers GLIBC_$max_glibc" \
  test "$(printf '%s\n%s\n' "$libc_min" "$max_glibc" | sort -V | tail -1)" = "$libc_min"
if [ "$max_glibcxx" -gt 0 ]; then
  gcc_needed=${glibcxx_gcc[$max_glibcxx]:-unknown}
  check "libstdc++6 (>= $(dep_min libstdc++6)) covers GLIBCXX_3.4.$max_glibcxx (GCC $gcc_needed)" \
    test "$gcc_needed" != unknown -a "$(dep_min libstdc++6)" -ge "$gcc_needed" 2>/dev/null
fi
check "assistd links libsystemd (sd_notify for Type=notify)" \
  bash -c "readelf -d '$work/root/usr/sbin/assistd' | grep -q 'NEEDED.*libsystemd.so.0'"

# GIVEN the SDK package WHEN inspected THEN it is ebike-plugin-sdk for all architectures, with
# the ABI headers and the CMake package, and holds no ELF file (which would make "all" a lie)
check "sdk: Package is ebike-plugin-sdk" test "$(field "$sdk" Package)" = ebike-plugin-sdk
check "sdk: Architecture is all" test "$(field "$sdk" Architecture)" = all
check "sdk: Version is the project's ($version)" test "$(field "$sdk" Version)" = "$version"
dpkg-deb -x "$sdk" "$work/sdk"
for path in usr/include/ebike/plugin/abi.h usr/include/ebike/plugin/cxx.hpp \
    usr/lib/cmake/ebike_plugin_sdk/ebike_plugin_sdkConfig.cmake \
    usr/lib/cmake/ebike_plugin_sdk/ebike_plugin_sdkConfigVersion.cmake \
    usr/lib/cmake/ebike_plugin_sdk/ebike_plugin_sdkTargets.cmake; do
  check "sdk contains /$path" test -f "$work/sdk/$path"
done
check "sdk holds no ELF file" bash -c "! find '$work/sdk' -type f -exec head -c 4 {} \\; -printf '\\n' | grep -q ELF"
check "sdk abi.h is plugins/sdk/include/ebike/plugin/abi.h" cmp "$work/sdk/usr/include/ebike/plugin/abi.h" "$src/plugins/sdk/include/ebike/plugin/abi.h"

if [ "$failures" -gt 0 ]; then
  echo "inspect_package: $failures check(s) failed for $deb_arch"
  exit 1
fi
echo "inspect_package: all checks passed for $deb_arch"
