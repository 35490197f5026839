#!/usr/bin/env bash
# open3d's wheel links against libusb-1.0 and the GL client libraries. Nothing to do when they are present;
# otherwise install them with apt-get, as root or through sudo when it needs no password (a CI runner's);
# otherwise say exactly what to install and fail.
set -euo pipefail
missing=()
ldconfig -p | grep -q 'libusb-1\.0\.so\.0' || missing+=(libusb-1.0-0)
ldconfig -p | grep -q 'libGL\.so\.1' || missing+=(libgl1)
ldconfig -p | grep -q 'libEGL\.so\.1' || missing+=(libegl1)
[ ${#missing[@]} -eq 0 ] && exit 0
as_root=()
if [ "$(id -u)" -ne 0 ] && command -v sudo >/dev/null && sudo -n true 2>/dev/null; then
    as_root=(sudo -n)
fi
if command -v apt-get >/dev/null && { [ "$(id -u)" -eq 0 ] || [ ${#as_root[@]} -gt 0 ]; }; then
    echo "installing system libraries open3d needs: ${missing[*]}"
    "${as_root[@]}" apt-get update -qq
    "${as_root[@]}" env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${missing[@]}" >/dev/null
else
    echo "open3d needs these system packages: ${missing[*]}" >&2
    echo "install them with: sudo apt-get install ${missing[*]}" >&2
    echo "(or your distribution's packages providing libusb-1.0.so.0, libGL.so.1 and libEGL.so.1)" >&2
    exit 1
fi
