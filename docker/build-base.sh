#!/usr/bin/env bash
# Build the base image of tandem's Dockerfile (tandem-base:<suite>) from Debian packages,
# without any image registry: debootstrap a minimal Debian into a temporary directory and
# `docker import` it.
#
#   docker/build-base.sh [--force] [--suite SUITE] [--tag IMAGE]
#
# Where the packages come from is read from THIS machine at run time, never from this file:
#   - the Debian mirror: TANDEM_DEBIAN_MIRROR if set, else the first enabled `deb` source for
#     SUITE in /etc/apt/sources.list.d/*.sources (deb822), /etc/apt/sources.list.d/*.list or
#     /etc/apt/sources.list; the `SUITE-security` source likewise, if there is one;
#   - the HTTP(S) proxy: http_proxy / https_proxy from the environment, else apt's
#     Acquire::http::Proxy / Acquire::https::Proxy (apt-config);
#   - the archive keyring: the source's Signed-By, else debootstrap's default.
#
# The image holds python3, python3-venv, python3-pip and ca-certificates on a --variant=minbase
# system, plus what the manylinux wheels tandem uses do not bundle: libgomp1 (OpenMP, for
# pin's pinocchio) and libquadmath0 (for pin's boost). Checked with ldd over every .so in the
# venv. Headless MuJoCo (no viewer, no rendering) needs no libgl1/libegl1.
#
# Real users with a registry do not need this script: build with a public base instead, e.g.
#   docker build --build-arg BASE_IMAGE=python:3.11-slim-bookworm -t tandem:latest .
#
# Skips the build if the image already exists, unless --force. Needs root (debootstrap).
set -euo pipefail

SUITE=""
TAG=""
FORCE=0
while [[ $# -gt 0 ]]; do
  case "$1" in
    --force) FORCE=1 ;;
    --suite) SUITE="$2"; shift ;;
    --tag) TAG="$2"; shift ;;
    -h|--help) sed -n '2,/^set -euo/p' "$0" | sed '$d; s/^# \{0,1\}//'; exit 0 ;;
    *) echo "build-base.sh: unknown argument $1" >&2; exit 2 ;;
  esac
  shift
done
SUITE="${SUITE:-${TANDEM_DEBIAN_SUITE:-bookworm}}"
TAG="${TAG:-tandem-base:${SUITE}}"
PACKAGES="python3,python3-venv,python3-pip,ca-certificates,libgomp1,libquadmath0"

say() { echo "build-base: $*" >&2; }

if [[ $FORCE -eq 0 ]] && docker image inspect "$TAG" >/dev/null 2>&1; then
  say "$TAG exists, skipping (use --force to rebuild)"
  exit 0
fi
if [[ $(id -u) -ne 0 ]]; then
  say "debootstrap needs root: run with sudo"
  exit 1
fi
if ! command -v debootstrap >/dev/null 2>&1; then
  say "installing debootstrap"
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq debootstrap >/dev/null
fi

# -- the machine's apt sources: "URI<TAB>SIGNED_BY" of the first deb source carrying a suite --
source_for() {  # $1 = suite
  local suite="$1" f
  shopt -s nullglob
  for f in /etc/apt/sources.list.d/*.sources; do
    awk -v want="$suite" '
      function flush() {
        if (types ~ /(^| )deb( |$)/ && enabled != "no" && (" " suites " ") ~ (" " want " ") && uris != "") {
          split(uris, u, " "); print u[1] "\t" signed; found = 1; exit
        }
        types = ""; uris = ""; suites = ""; signed = ""; enabled = ""
      }
      /^[ \t]*#/ { next }
      /^[ \t]*$/ { flush(); next }
      {
        line = $0; key = tolower(line); sub(/:.*/, "", key); sub(/^[^:]*:[ \t]*/, "", line)
        if (key == "types") types = line
        else if (key == "uris") uris = line
        else if (key == "suites") suites = line
        else if (key == "signed-by") signed = line
        else if (key == "enabled") enabled = tolower(line)
      }
      END { if (!found) flush() }
    ' "$f" | head -n1
  done
  for f in /etc/apt/sources.list.d/*.list /etc/apt/sources.list; do
    [[ -f $f ]] || continue
    awk -v want="$suite" '
      $1 == "deb" {
        i = 2; signed = ""
        if ($i ~ /^\[/) {
          while (i <= NF) {
            if ($i ~ /signed-by=/) { signed = $i; sub(/.*signed-by=/, "", signed); sub(/\]$/, "", signed) }
            if ($i ~ /\]$/) { i++; break }
            i++
          }
        }
        if ($(i + 1) == want) { print $i "\t" signed; exit }
      }
    ' "$f"
  done
  shopt -u nullglob
}

MAIN="$(source_for "$SUITE" | head -n1 || true)"
MIRROR="${TANDEM_DEBIAN_MIRROR:-${MAIN%%$'\t'*}}"
KEYRING="${MAIN#*$'\t'}"
[[ "$KEYRING" == "$MAIN" ]] && KEYRING=""
SECURITY="$(source_for "${SUITE}-security" | head -n1 || true)"
SECURITY="${SECURITY%%$'\t'*}"
if [[ -z "$MIRROR" ]]; then
  say "no apt source for suite $SUITE on this machine: set TANDEM_DEBIAN_MIRROR"
  exit 1
fi

# -- the machine's proxy -------------------------------------------------------------------------
eval "$(apt-config shell APT_HTTP_PROXY Acquire::http::Proxy APT_HTTPS_PROXY Acquire::https::Proxy)"
if [[ -z "${http_proxy:-}" && -n "${APT_HTTP_PROXY:-}" && "${APT_HTTP_PROXY}" != DIRECT ]]; then
  export http_proxy="$APT_HTTP_PROXY"
fi
if [[ -z "${https_proxy:-}" && -n "${APT_HTTPS_PROXY:-}" && "${APT_HTTPS_PROXY}" != DIRECT ]]; then
  export https_proxy="$APT_HTTPS_PROXY"
fi

WORK="$(mktemp -d /var/tmp/tandem-base.XXXXXX)"
ROOTFS="$WORK/rootfs"
cleanup() {
  for m in proc sys dev/pts dev; do umount -l "$ROOTFS/$m" 2>/dev/null || true; done
  rm -rf --one-file-system "$WORK"
}
trap cleanup EXIT

start=$(date +%s)
say "debootstrap $SUITE (minbase) with $PACKAGES"
keyring_opt=()
if [[ -n "$KEYRING" && -f "$KEYRING" ]]; then keyring_opt=(--keyring="$KEYRING"); fi
debootstrap --variant=minbase --include="$PACKAGES" "${keyring_opt[@]}" \
  "$SUITE" "$ROOTFS" "$MIRROR" >"$WORK/debootstrap.log" 2>&1 || {
  tail -n 30 "$WORK/debootstrap.log" >&2
  [[ -f "$ROOTFS/debootstrap/debootstrap.log" ]] && tail -n 30 "$ROOTFS/debootstrap/debootstrap.log" >&2
  exit 1
}

# Same sources as the machine (updates and security too) and the security updates applied.
{
  echo "deb $MIRROR $SUITE main"
  echo "deb $MIRROR ${SUITE}-updates main"
  [[ -n "$SECURITY" ]] && echo "deb $SECURITY ${SUITE}-security main"
} >"$ROOTFS/etc/apt/sources.list"
cp /etc/resolv.conf "$ROOTFS/etc/resolv.conf"
mount -t proc proc "$ROOTFS/proc"
say "applying updates"
chroot "$ROOTFS" /usr/bin/env -i PATH=/usr/sbin:/usr/bin:/sbin:/bin DEBIAN_FRONTEND=noninteractive \
  ${http_proxy:+http_proxy="$http_proxy"} ${https_proxy:+https_proxy="$https_proxy"} \
  sh -c 'apt-get update -qq && apt-get -y -qq -o Dpkg::Options::=--force-confold upgrade && apt-get clean' \
  >"$WORK/upgrade.log" 2>&1 || { tail -n 30 "$WORK/upgrade.log" >&2; exit 1; }
umount -l "$ROOTFS/proc"

# Smaller: no package lists, caches, docs, man pages or locales (the image uses C.UTF-8).
rm -rf "$ROOTFS"/var/lib/apt/lists/* "$ROOTFS"/var/cache/apt/*.bin "$ROOTFS"/var/cache/apt/archives/*.deb \
  "$ROOTFS"/usr/share/doc/* "$ROOTFS"/usr/share/man/* "$ROOTFS"/usr/share/info/* \
  "$ROOTFS"/usr/share/locale/* "$ROOTFS"/var/log/*.log "$ROOTFS"/var/log/apt/* "$ROOTFS"/tmp/* \
  "$ROOTFS"/debootstrap
: >"$ROOTFS/etc/resolv.conf"
echo "tandem" >"$ROOTFS/etc/hostname"

say "docker import -> $TAG"
tar --numeric-owner --xattrs -C "$ROOTFS" -c . | docker import \
  --change 'ENV LANG=C.UTF-8' \
  --change 'ENV PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin' \
  --change 'CMD ["/bin/bash"]' \
  --message "debootstrap --variant=minbase $SUITE + $PACKAGES" \
  - "$TAG" >/dev/null
say "built $TAG in $(( $(date +%s) - start )) s, $(docker image inspect -f '{{.Size}}' "$TAG" | awk '{printf "%.0f MB", $1/1e6}')"
