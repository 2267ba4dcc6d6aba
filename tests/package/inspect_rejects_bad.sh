#!/usr/bin/env bash
# Companion of inspect_package.sh: feeds it deliberately broken copies of the good packages and
# requires each to be rejected, so that a check which can no longer fail is noticed.
# Usage: inspect_rejects_bad.sh ARCH PACKAGE_DIR SOURCE_DIR
set -euo pipefail
arch=${1:?usage: inspect_rejects_bad.sh ARCH PACKAGE_DIR SOURCE_DIR}
pkgdir=${2:?usage: inspect_rejects_bad.sh ARCH PACKAGE_DIR SOURCE_DIR}
src=${3:?usage: inspect_rejects_bad.sh ARCH PACKAGE_DIR SOURCE_DIR}
here=$(cd "$(dirname "$0")" && pwd)
case "$arch" in
  aarch64) deb_arch=arm64 ;;
  armhf) deb_arch=armhf ;;
  *) echo "inspect_rejects_bad: unknown ARCH $arch" >&2; exit 2 ;;
esac
deb=$(ls "$pkgdir"/assistd_*_"$deb_arch".deb)
sdk=$(ls "$pkgdir"/ebike-plugin-sdk_*_all.deb)
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

# GIVEN the good packages WHEN inspected THEN they pass (else the companions prove nothing)
bash "$here/inspect_package.sh" "$arch" "$pkgdir" "$src" >"$work/good.log" ||
  { cat "$work/good.log"; echo "inspect_rejects_bad: the good packages fail already"; exit 1; }

failures=0
# variant NAME EDIT_COMMAND: rebuilds the assistd package after EDIT_COMMAND changed its tree
# ($tree), expects inspect_package.sh to fail on it and prints the check that caught it.
variant() {
  local name=$1 edit=$2
  local dir=$work/$name
  mkdir -p "$dir/out"
  dpkg-deb -R "$deb" "$dir/tree"
  tree=$dir/tree bash -c "$edit"
  # -Znone: these copies live for one check; compressing seven of them costs minutes under load.
  dpkg-deb --root-owner-group -Znone -b "$dir/tree" "$dir/out/$(basename "$deb")" >/dev/null
  cp "$sdk" "$dir/out/"
  if bash "$here/inspect_package.sh" "$arch" "$dir/out" "$src" >"$dir/log" 2>&1; then
    echo "FAIL $name: accepted"
    failures=$((failures + 1))
  else
    echo "ok   $name: rejected by: $(grep -m1 '^FAIL' "$dir/log")"
  fi
}

# GIVEN a package without conffiles WHEN inspected THEN rejected (an upgrade would overwrite the
# owner's configuration)
variant no_conffiles 'rm "$tree/DEBIAN/conffiles"'
# GIVEN a package whose Architecture field is the build host's WHEN inspected THEN rejected
variant wrong_architecture 'sed -i "s/^Architecture: .*/Architecture: amd64/" "$tree/DEBIAN/control"'
# GIVEN a package missing one built-in plugin WHEN inspected THEN rejected
variant missing_plugin 'rm "$tree/usr/lib/ebike/plugins/libebike_strategy_sppt.so"'
# GIVEN a package whose Depends lost libsystemd0 WHEN inspected THEN rejected (assistd needs it)
variant depends_without_libsystemd 'sed -i "s/, libsystemd0//" "$tree/DEBIAN/control"'
# GIVEN a package holding a host (x86-64) binary as assistctl WHEN inspected THEN rejected
variant host_binary 'cp /bin/true "$tree/usr/bin/assistctl"'
# GIVEN a postinst that starts the service WHEN inspected THEN rejected (never drive a motor
# before the owner has configured the backend)
variant postinst_starts 'printf "systemctl enable --now assistd.service\n" >>"$tree/DEBIAN/postinst"'
# GIVEN a group-writable plugin directory WHEN inspected THEN rejected (the host refuses to load)
variant writable_plugin_dir 'chmod g+w "$tree/usr/lib/ebike/plugins"'

if [ "$failures" -gt 0 ]; then
  echo "inspect_rejects_bad: $failures broken package(s) accepted"
  exit 1
fi
echo "inspect_rejects_bad: every broken package rejected"
