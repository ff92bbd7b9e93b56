#!/usr/bin/env bash
# Staging folders for the GPU device that fit its 64 MiB per call beside *this* tree.
#
#   bash scripts/device_prepare.sh [EXTRA_REQUIREMENT ...]     (default extras: the gymnasium wheels)
#
# ../shared/device/prepare.sh packs Warp (two parts) and the wheels into .gpu1/ and .gpu2/, sized
# for a tree of a few MB. Every call also carries the tracked and untracked-not-ignored files, and
# models/ (the committed policies, ~9 MB each) made the tree too large for those two folders. This
# runs prepare.sh, then re-splits Warp's archive so that each folder plus the tree stays under the
# limit, and puts the wheels and prepare.sh's install.sh into the last folder:
#
#   call 1 .. K-1, carry [".gpuI"]:  mkdir -p /tmp/gpu && cp .gpuI/* /tmp/gpu/
#   call K,        carry [".gpuK"]:  bash .gpuK/install.sh && ...the first real job...
#
# (install.sh joins /tmp/gpu/warp.part.* with its own parts.) The calls follow each other within
# ~30 s (a machine idles back after that). Prints the calls to make.
set -euo pipefail
root=$(git rev-parse --show-toplevel)
cd "$root"
[ $# -gt 0 ] || set -- gymnasium==1.4.0 farama-notifications==0.0.6
bash ../shared/device/prepare.sh "$@" >/dev/null
limit=$((64 * 1024 * 1024))
# what travels besides the carried folder: tracked + untracked files git does not ignore
tree=$( { git ls-files -z --cached --others --exclude-standard | xargs -0 -r stat -c %s 2>/dev/null || true; } \
  | awk '{s += $1} END {print s + 0}')
budget=$((limit - tree - 2 * 1024 * 1024))  # 2 MiB margin (folder entries, files added later)
wheels=$(cat .gpu2/*.whl .gpu2/install.sh | wc -c)
[ "$budget" -gt $((wheels + 4 * 1024 * 1024)) ] || {
  echo "device_prepare: the tree is $((tree / 1048576)) MiB: too large to carry the wheels beside it" >&2
  exit 2
}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
cat .gpu1/warp.part.* .gpu2/warp.part.* > "$tmp/warp.tar.xz"
mkdir "$tmp/wheels"
mv .gpu2/*.whl .gpu2/install.sh "$tmp/wheels/"
rm -rf .gpu[0-9]*
split -b "$budget" "$tmp/warp.tar.xz" "$tmp/warp.part."
parts=("$tmp"/warp.part.*)
k=0
for p in "${parts[@]}"; do
  k=$((k + 1))
  mkdir -p ".gpu$k"
  mv "$p" ".gpu$k/"
done
last_size=$(stat -c %s ".gpu$k/$(basename "${parts[-1]}")")
if [ $((last_size + wheels)) -gt "$budget" ]; then k=$((k + 1)); mkdir -p ".gpu$k"; fi
mv "$tmp"/wheels/* ".gpu$k/"
# install.sh copies its own folder's Warp parts to /tmp/gpu; a last folder of wheels alone has none
# (the unmatched glob would stop install.sh), so there it copies nothing.
if ! ls ".gpu$k"/warp.part.* >/dev/null 2>&1; then
  grep -q '^cp "$here"/warp.part.a\[b-z\] /tmp/gpu/$' ".gpu$k/install.sh" || {
    echo "device_prepare: install.sh no longer has the line this script adapts" >&2; exit 2; }
  sed -i 's|^cp "$here"/warp.part.a\[b-z\] /tmp/gpu/$|: # the Warp parts came in the earlier calls|' ".gpu$k/install.sh"
fi
for d in .gpu[0-9]*; do grep -qxF "/$d/" .git/info/exclude 2>/dev/null || echo "/$d/" >> .git/info/exclude; done
echo "tree $((tree / 1048576)) MiB; per-call budget $((budget / 1048576)) MiB; $k staging calls:"
for i in $(seq 1 $k); do
  size=$(du -sm ".gpu$i" | cut -f1)
  if [ "$i" -lt "$k" ]; then
    echo "  call $i: carry [\".gpu$i\"] (${size} MiB): mkdir -p /tmp/gpu && cp .gpu$i/* /tmp/gpu/"
  else
    echo "  call $i: carry [\".gpu$i\"] (${size} MiB): bash .gpu$i/install.sh && export PYTHONPATH=/tmp/site:\$PWD && ..."
  fi
done
