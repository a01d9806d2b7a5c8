#!/usr/bin/env bash
# Make sure Mesa's EGL and OSMesa are present (offscreen rendering without a GPU or a screen).
# Installs them with apt-get when running as root; otherwise prints the command and fails.
set -euo pipefail
pkgs=()
ldconfig -p | grep -q 'libEGL.so.1' || pkgs+=(libegl1)
ldconfig -p | grep -q 'libEGL_mesa.so.0' || pkgs+=(libegl-mesa0 libgl1-mesa-dri)
ldconfig -p | grep -q 'libOSMesa.so' || pkgs+=(libosmesa6)
[ ${#pkgs[@]} -eq 0 ] && exit 0
if [ "$(id -u)" -eq 0 ] && command -v apt-get >/dev/null; then
  echo "installing ${pkgs[*]} for offscreen rendering"
  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${pkgs[@]}" >/dev/null
else
  echo "missing offscreen GL libraries; install them with: sudo apt-get install -y ${pkgs[*]}" >&2
  exit 1
fi
