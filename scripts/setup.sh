#!/usr/bin/env bash
# Install what sphshear needs on Debian 12 and build Kokkos + Kokkos Kernels 3.4.1 (OpenMP + Serial)
# from Debian's own trilinos source package into a cached prefix, or a Kokkos 4.x from source trees you give.
#
#   scripts/setup.sh [--prefix DIR] [--no-apt] [--no-kokkos] [--gpu-compile cuda|hip] [--jobs N]
#   scripts/setup.sh --kokkos-source DIR [--kokkos-kernels-source DIR] [--backend openmp|serial|cuda|hip]
#                    [--arch NAME] [--prefix DIR] [--no-apt] [--jobs N]
#
# The prefix (default: $SPHSHEAR_DEPS, else /opt/sphshear-deps as root, else ~/.cache/sphshear-deps)
# receives kokkos-3.4.1-openmp/ with a stamp of the versions and options it was built with; a complete,
# matching install is reused, anything else is rebuilt. Prints the Kokkos_ROOT to use on its last line.
# --no-apt never calls apt-get (missing packages are an error); --no-kokkos installs only the Debian
# packages (for GPU builds against your own Kokkos 4.x) and prints nothing on stdout.
# --gpu-compile cuda builds kokkos-3.4.1-cuda-compile/ instead: Kokkos 3.4.1 with CUDA (Turing, sm_75) and
# Serial, with three local changes for CUDA 12-13, compiled with the machine's nvcc. --gpu-compile hip
# installs Debian's HIP compiler (hipcc, ROCm 5.2) and builds kokkos-3.4.1-hip-compile/: Kokkos 3.4.1 with
# HIP (MI100, gfx908) and Serial, unchanged. Both serve to compile the project's device code on a machine
# without a GPU (scripts/gpu-compile-check.sh); run GPU builds on Kokkos 4.x.
# --kokkos-source DIR builds the Kokkos 4.x (or newer) of the source tree DIR (a release archive or a git
# checkout) with Kokkos Kernels from --kokkos-kernels-source (default: a kokkos-kernels* directory beside
# DIR) into kokkos-VERSION-BACKEND[-ARCH]/, for the backend --backend (openmp: OpenMP + Serial, the
# default; serial; cuda: CUDA + Serial through Kokkos' nvcc_wrapper; hip: HIP + Serial with hipcc). --arch
# is a Kokkos architecture name (HOPPER90, AMPERE80, AMD_GFX90A, ...); without it, cuda takes the compute
# capability that nvidia-smi reports (HOPPER90 when there is no GPU), hip lets Kokkos detect the GPU. The
# trees are copied before building; for CUDA 13 and newer the copy of a Kokkos that predates it is adapted
# in the places listed below. The install is reused while the version, backend, architecture, compiler and
# the source trees' file lists and sizes stay the same.
set -euo pipefail

KOKKOS_VERSION=3.4.1
TRILINOS_VERSION=13.2.0
TRILINOS_SHA256=0ddb47784ba7b8a6b9a07a4822b33be508feb4ccd54301b2a5d10c9e54524b90
KOKKOS_OPTIONS="-DKokkos_ENABLE_OPENMP=ON -DKokkos_ENABLE_SERIAL=ON -DCMAKE_CXX_STANDARD=17 -DCMAKE_BUILD_TYPE=Release -DCMAKE_POSITION_INDEPENDENT_CODE=ON"
KK_OPTIONS="-DKokkosKernels_ADD_DEFAULT_ETI=OFF -DKokkosKernels_INST_DOUBLE=OFF -DKokkosKernels_INST_FLOAT=OFF -DKokkosKernels_INST_COMPLEX_DOUBLE=OFF -DKokkosKernels_INST_COMPLEX_FLOAT=OFF -DKokkosKernels_INST_ORDINAL_INT=OFF -DKokkosKernels_INST_ORDINAL_INT64_T=OFF -DKokkosKernels_INST_OFFSET_INT=OFF -DKokkosKernels_INST_OFFSET_SIZE_T=OFF -DKokkosKernels_INST_LAYOUTLEFT=OFF -DKokkosKernels_INST_LAYOUTRIGHT=OFF -DKokkosKernels_ENABLE_TESTS=OFF -DCMAKE_BUILD_TYPE=Release -DCMAKE_CXX_STANDARD=17"

HIP_PACKAGES="hipcc libamdhip64-dev rocm-device-libs"
PACKAGES="g++ cmake ninja-build pkg-config xz-utils libhdf5-dev hdf5-tools libgtest-dev libgmock-dev libbenchmark-dev
libtomlplusplus-dev libcli11-dev libfmt-dev python3 python3-numpy python3-scipy python3-matplotlib python3-h5py python3-meshio
libopenmpi-dev openmpi-bin"

say() { printf '[setup] %s\n' "$*" >&2; }
die() { printf '[setup] error: %s\n' "$*" >&2; exit 1; }
# install_project NAME SOURCE BUILD CXX [CMAKE ARGS...]: configures, builds and installs one CMake project
# into $kroot with Ninja and $jobs jobs; on failure the last lines of its log and an error.
install_project() {
  local name=$1 src=$2 build=$3 cxx=$4
  shift 4
  cmake -S "$src" -B "$build" -G Ninja -DCMAKE_INSTALL_PREFIX="$kroot" -DCMAKE_CXX_COMPILER="$cxx" "$@" \
    >"$build.configure.log" 2>&1 || { tail -n 40 "$build.configure.log" >&2; die "$name configure failed"; }
  cmake --build "$build" -j "$jobs" >"$build.build.log" 2>&1 \
    || { tail -n 40 "$build.build.log" >&2; die "$name build failed"; }
  cmake --install "$build" >/dev/null
}

prefix="${SPHSHEAR_DEPS:-}"
use_apt=1
build_kokkos=1
variant=openmp
jobs=$(nproc 2>/dev/null || echo 2)
ksrc=""
kksrc=""
backend=openmp
arch=""
while [ $# -gt 0 ]; do
  case "$1" in
    --prefix) prefix="$2"; shift 2 ;;
    --prefix=*) prefix="${1#--prefix=}"; shift ;;
    --no-apt) use_apt=0; shift ;;
    --no-kokkos) build_kokkos=0; shift ;;
    --gpu-compile)
      [ $# -ge 2 ] || die "--gpu-compile needs a backend (cuda or hip)"
      case "$2" in cuda|hip) variant="$2-compile" ;; *) die "--gpu-compile $2: the backend must be cuda or hip" ;; esac
      shift 2 ;;
    --jobs) jobs="$2"; shift 2 ;;
    --kokkos-source) [ $# -ge 2 ] || die "--kokkos-source needs a directory"; ksrc="$2"; shift 2 ;;
    --kokkos-kernels-source) [ $# -ge 2 ] || die "--kokkos-kernels-source needs a directory"; kksrc="$2"; shift 2 ;;
    --backend)
      [ $# -ge 2 ] || die "--backend needs a value (openmp, serial, cuda or hip)"
      case "$2" in openmp|serial|cuda|hip) backend="$2" ;; *) die "--backend $2: allowed are openmp, serial, cuda, hip" ;; esac
      shift 2 ;;
    --arch) [ $# -ge 2 ] || die "--arch needs a Kokkos architecture name"; arch="$2"; shift 2 ;;
    -h|--help) sed -n '2,27p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) die "unknown option '$1' (allowed: --prefix DIR, --no-apt, --no-kokkos, --gpu-compile cuda|hip, --jobs N, --kokkos-source DIR, --kokkos-kernels-source DIR, --backend B, --arch NAME)" ;;
  esac
done
if [ -z "$ksrc" ] && { [ -n "$kksrc" ] || [ "$backend" != openmp ] || [ -n "$arch" ]; }; then
  die "--kokkos-kernels-source, --backend and --arch go with --kokkos-source DIR"
fi
if [ -n "$ksrc" ] && [ "$variant" != openmp ]; then die "--gpu-compile and --kokkos-source exclude each other"; fi
if [ -z "$prefix" ]; then
  if [ "$(id -u)" = 0 ]; then prefix=/opt/sphshear-deps; else prefix="$HOME/.cache/sphshear-deps"; fi
fi

# ---- 1. Debian packages -------------------------------------------------------------------------
missing=""
wanted="$PACKAGES"
if [ "$variant" = hip-compile ]; then wanted="$PACKAGES $HIP_PACKAGES"; fi
if ! command -v dpkg-query >/dev/null; then
  # Another distribution (a cluster's RHEL, say): its packages are not checked here; CMake names what it
  # cannot find (HDF5, GoogleTest, fmt, ...).
  say "not a Debian system (no dpkg-query): the dependencies are not checked here"
  wanted=""
fi
for p in $wanted; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q 'install ok installed' || missing="$missing $p"
done
if [ -n "$missing" ]; then
  if [ "$use_apt" = 1 ] && [ "$(id -u)" = 0 ]; then
    say "installing Debian packages:$missing"
    export DEBIAN_FRONTEND=noninteractive DEBCONF_NOWARNINGS=yes
    apt-get update -qq || die "apt-get update failed (no network?): install$missing by other means, or run with --no-apt"
    # shellcheck disable=SC2086
    apt-get install -y -qq --no-install-recommends $missing >/dev/null || die "apt-get install$missing failed"
  else
    die "missing Debian packages:$missing (install them as root, or run this script as root)"
  fi
else
  say "Debian packages: all present"
fi
if [ "$build_kokkos" = 0 ]; then
  say "skipping the Kokkos build (--no-kokkos)"
  exit 0
fi

# ---- 2a. Kokkos 4.x + Kokkos Kernels from source trees the user gives -------------------------
if [ -n "$ksrc" ]; then
  [ -f "$ksrc/CMakeLists.txt" ] && [ -d "$ksrc/core/src" ] || die "--kokkos-source $ksrc: not a Kokkos source tree (no CMakeLists.txt and core/src)"
  ksrc=$(cd "$ksrc" && pwd)
  if [ -z "$kksrc" ]; then
    for d in "$(dirname "$ksrc")"/kokkos-kernels*; do
      [ -f "$d/CMakeLists.txt" ] && [ -d "$d/blas" ] && { kksrc="$d"; break; }
    done
    [ -n "$kksrc" ] || die "no Kokkos Kernels source beside $ksrc: give it with --kokkos-kernels-source DIR"
  fi
  [ -f "$kksrc/CMakeLists.txt" ] && [ -d "$kksrc/blas" ] || die "--kokkos-kernels-source $kksrc: not a Kokkos Kernels source tree"
  kksrc=$(cd "$kksrc" && pwd)
  version_of() {  # the MAJOR.MINOR.PATCH that a Kokkos or Kokkos Kernels top-level CMakeLists.txt sets
    local f="$1" pre="$2" M m p
    M=$(sed -n "s/^ *set *( *${pre}_VERSION_MAJOR *\([0-9][0-9]*\).*/\1/Ip" "$f" | head -n 1)
    m=$(sed -n "s/^ *set *( *${pre}_VERSION_MINOR *\([0-9][0-9]*\).*/\1/Ip" "$f" | head -n 1)
    p=$(sed -n "s/^ *set *( *${pre}_VERSION_PATCH *\([0-9][0-9]*\).*/\1/Ip" "$f" | head -n 1)
    [ -n "$M" ] && [ -n "$m" ] && [ -n "$p" ] && printf '%d.%d.%02d' "$M" "$m" "$p"
  }
  kver=$(version_of "$ksrc/CMakeLists.txt" Kokkos) || die "cannot read the Kokkos version from $ksrc/CMakeLists.txt"
  kkver=$(version_of "$kksrc/CMakeLists.txt" KokkosKernels) || die "cannot read the Kokkos Kernels version from $kksrc/CMakeLists.txt"
  case "$kver" in 3.*|2.*|1.*) die "$ksrc holds Kokkos $kver: --kokkos-source is for Kokkos 4.x (setup.sh without it builds 3.4.1)" ;; esac
  [ "${kver%.*}" = "${kkver%.*}" ] || say "warning: Kokkos $kver with Kokkos Kernels $kkver (releases usually pair the same major.minor)"

  cxx=g++
  kopts="-DCMAKE_CXX_STANDARD=17 -DCMAKE_BUILD_TYPE=Release -DKokkos_ENABLE_SERIAL=ON"
  release="cxx=$(g++ -dumpfullversion)"
  nvcc_major=0
  case "$backend" in
    openmp) kopts="$kopts -DKokkos_ENABLE_OPENMP=ON -DCMAKE_POSITION_INDEPENDENT_CODE=ON" ;;
    serial) kopts="$kopts -DCMAKE_POSITION_INDEPENDENT_CODE=ON" ;;
    cuda)
      if ! command -v nvcc >/dev/null && [ -x /usr/local/cuda/bin/nvcc ]; then export PATH="/usr/local/cuda/bin:$PATH"; fi
      command -v nvcc >/dev/null || die "--backend cuda needs nvcc (not on PATH, nor in /usr/local/cuda/bin)"
      nvcc_release=$(nvcc --version | sed -n 's/.*release \([0-9][0-9]*\.[0-9][0-9]*\).*/\1/p')
      [ -n "$nvcc_release" ] || die "could not read the CUDA release from 'nvcc --version'"
      nvcc_major=${nvcc_release%%.*}
      release="$release cuda=$nvcc_release"
      if [ -z "$arch" ]; then
        cc=""
        if command -v nvidia-smi >/dev/null; then
          cc=$(nvidia-smi --query-gpu=compute_cap --format=csv,noheader 2>/dev/null | head -n 1 | tr -d ' .' || true)
        fi
        if [ -n "$cc" ]; then
          arch=$(sed -n "s/^ *check_cuda_arch( *\([A-Z0-9_]*\) *sm_$cc *).*/\1/p" "$ksrc/cmake/kokkos_arch.cmake" | head -n 1)
          [ -n "$arch" ] || die "the GPU reports compute capability $cc, which Kokkos $kver does not list: give --arch"
          say "GPU of compute capability $cc: Kokkos architecture $arch"
        else
          arch=HOPPER90
          say "no GPU found (nvidia-smi): building for $arch (give --arch for another)"
        fi
      fi
      sm=$(sed -n "s/^ *check_cuda_arch( *$arch *\(sm_[0-9]*\) *).*/\1/p" "$ksrc/cmake/kokkos_arch.cmake" | head -n 1)
      [ -n "$sm" ] || die "--arch $arch is not a CUDA architecture of Kokkos $kver (see check_cuda_arch in $ksrc/cmake/kokkos_arch.cmake)"
      kopts="$kopts -DKokkos_ENABLE_CUDA=ON -DKokkos_ARCH_$arch=ON"
      ;;
    hip)
      command -v hipcc >/dev/null || die "--backend hip needs hipcc on PATH (e.g. /opt/rocm/bin)"
      release="$release hip=$(hipcc --version 2>/dev/null | sed -n 's/^HIP version: *//p' | head -n 1)"
      cxx=hipcc
      # rocThrust (which Kokkos 4 uses for its sorts on HIP when it finds it) is not needed, and Debian's ROCm
      # has none.
      kopts="$kopts -DKokkos_ENABLE_HIP=ON -DKokkos_ENABLE_ROCTHRUST=OFF${arch:+ -DKokkos_ARCH_$arch=ON}"
      ;;
  esac
  # The trees' identity for the cache: their version, path, and the list of files with their sizes.
  tree_sum() { (cd "$1" && find . -type f ! -path './.git/*' -printf '%P %s\n' | LC_ALL=C sort | sha256sum | cut -c1-16); }
  kroot="$prefix/kokkos-$kver-$backend${arch:+-$(printf '%s' "$arch" | tr '[:upper:]' '[:lower:]')}"
  stamp_text="kokkos=$kver source=$ksrc tree=$(tree_sum "$ksrc") kokkos-kernels=$kkver source=$kksrc tree=$(tree_sum "$kksrc") $release
kokkos: $kopts
kokkos-kernels: $KK_OPTIONS"
  if [ -f "$kroot/.sphshear-stamp" ] && [ "$(cat "$kroot/.sphshear-stamp")" = "$stamp_text" ] \
     && [ -f "$kroot/lib/cmake/Kokkos/KokkosConfig.cmake" -o -f "$kroot/lib64/cmake/Kokkos/KokkosConfig.cmake" ] \
     && { [ -f "$kroot/lib/cmake/KokkosKernels/KokkosKernelsConfig.cmake" ] || [ -f "$kroot/lib64/cmake/KokkosKernels/KokkosKernelsConfig.cmake" ]; }; then
    say "Kokkos $kver ($backend${arch:+, $arch}) and Kokkos Kernels $kkver already complete in $kroot"
    echo "$kroot"
    exit 0
  fi
  say "building Kokkos $kver ($backend${arch:+, $arch}) and Kokkos Kernels $kkver from $ksrc and $kksrc into $kroot"
  work=$(mktemp -d "${TMPDIR:-/tmp}/sphshear-kokkos.XXXXXX")
  trap 'rm -rf "$work"' EXIT
  cp -a "$ksrc" "$work/kokkos"
  if [ "$backend" = cuda ]; then
    # Kokkos releases before CUDA 13 call three runtime functions whose signatures CUDA 13 changed
    # (checked against Kokkos 4.6.01): cudaGraphAddDependencies (an edge-data argument), cudaMemAdvise and
    # cudaMemPrefetchAsync (a cudaMemLocation instead of a device number). Each call found in its 4.x form is
    # wrapped in '#if CUDART_VERSION >= 13000'; a Kokkos that already has the new forms is left as it is.
    # nvcc_wrapper's default architecture (sm_70 in 4.x, which CUDA 13 dropped) becomes the chosen one:
    # CMake's first test compile runs before Kokkos adds its own -arch flag.
    say "checking the copy of Kokkos $kver against CUDA $nvcc_release"
    python3 - "$work/kokkos" "$nvcc_major" "$sm" <<'PYEOF' || die "could not adapt the Kokkos source to CUDA $nvcc_release"
import re, sys
root, major, sm = sys.argv[1], int(sys.argv[2]), sys.argv[3]
def edit(path, old, new, what):
    full = f"{root}/{path}"
    with open(full) as f:
        s = f.read()
    if old not in s:
        print(f"[setup] {path}: {what}: not in its 4.x form, left as it is", file=sys.stderr)
        return
    with open(full, "w") as f:
        f.write(s.replace(old, new))
    print(f"[setup] {path}: {what}: adapted", file=sys.stderr)
w = open(f"{root}/bin/nvcc_wrapper").read()
w2 = re.sub(r'^default_arch="sm_[0-9]+"', f'default_arch="{sm}"', w, count=1, flags=re.M)
open(f"{root}/bin/nvcc_wrapper", "w").write(w2)
if major >= 13:
    inst = "core/src/Cuda/Kokkos_Cuda_Instance.hpp"
    edit(inst, "    return cudaGraphAddDependencies(graph, from, to, numDependencies);\n",
         "#if CUDART_VERSION >= 13000\n    return cudaGraphAddDependencies(graph, from, to, nullptr, numDependencies);\n"
         "#else\n    return cudaGraphAddDependencies(graph, from, to, numDependencies);\n#endif\n",
         "cudaGraphAddDependencies")
    edit(inst, "    return cudaMemAdvise(devPtr, count, advice, device);\n",
         "#if CUDART_VERSION >= 13000\n    cudaMemLocation location{};\n    location.type = cudaMemLocationTypeDevice;\n"
         "    location.id = device;\n    return cudaMemAdvise(devPtr, count, advice, location);\n"
         "#else\n    return cudaMemAdvise(devPtr, count, advice, device);\n#endif\n",
         "cudaMemAdvise")
    edit(inst, "    return cudaMemPrefetchAsync(devPtr, count, dstDevice,\n                                get_input_stream(stream));\n",
         "#if CUDART_VERSION >= 13000\n    cudaMemLocation location{};\n    location.type = cudaMemLocationTypeDevice;\n"
         "    location.id = dstDevice;\n    return cudaMemPrefetchAsync(devPtr, count, location, 0, get_input_stream(stream));\n"
         "#else\n    return cudaMemPrefetchAsync(devPtr, count, dstDevice,\n                                get_input_stream(stream));\n#endif\n",
         "cudaMemPrefetchAsync")
PYEOF
    cxx="$work/kokkos/bin/nvcc_wrapper"
  fi
  rm -rf "$kroot"
  say "configuring and building Kokkos core ($kopts)"
  # shellcheck disable=SC2086
  install_project Kokkos "$work/kokkos" "$work/build-kokkos" "$cxx" $kopts
  [ "$backend" = cuda ] && cxx="$kroot/bin/nvcc_wrapper"
  say "configuring and building Kokkos Kernels $kkver (no explicit instantiation)"
  # shellcheck disable=SC2086
  install_project "Kokkos Kernels" "$kksrc" "$work/build-kk" "$cxx" -DKokkos_ROOT="$kroot" $KK_OPTIONS
  printf '%s' "$stamp_text" > "$kroot/.sphshear-stamp"
  say "done: $kroot"
  echo "$kroot"
  exit 0
fi

# ---- 2. Kokkos + Kokkos Kernels from Debian's trilinos source ------------------------------------
kokkos_cxx=g++   # the compilers of the Kokkos and Kokkos Kernels builds (for CUDA: nvcc_wrapper, below)
kk_cxx=g++
gpu_release=""   # the GPU compiler's release, in the stamp
case "$variant" in
  cuda-compile)
    if ! command -v nvcc >/dev/null && [ -x /usr/local/cuda/bin/nvcc ]; then export PATH="/usr/local/cuda/bin:$PATH"; fi
    command -v nvcc >/dev/null || die "--gpu-compile cuda needs nvcc (not on PATH, nor in /usr/local/cuda/bin)"
    nvcc_release=$(nvcc --version | sed -n 's/.*release \([0-9][0-9]*\.[0-9][0-9]*\).*/\1/p')
    [ -n "$nvcc_release" ] || die "could not read the CUDA release from 'nvcc --version'"
    gpu_release="cuda=$nvcc_release"
    KOKKOS_OPTIONS="-DKokkos_ENABLE_CUDA=ON -DKokkos_ENABLE_CUDA_LAMBDA=ON -DKokkos_ENABLE_SERIAL=ON -DKokkos_ARCH_TURING75=ON -DCMAKE_CXX_STANDARD=17 -DCMAKE_BUILD_TYPE=Release"
    kroot="$prefix/kokkos-$KOKKOS_VERSION-cuda-compile"
    ;;
  hip-compile)
    command -v hipcc >/dev/null || die "--gpu-compile hip needs hipcc (Debian package hipcc)"
    # hipcc asks the (absent) GPU driver for its devices and prints a Python traceback when there is none;
    # the version line comes anyway.
    gpu_release="hip=$(hipcc --version 2>/dev/null | sed -n 's/^HIP version: *//p' | head -n 1)"
    [ "$gpu_release" != "hip=" ] || die "could not read the HIP version from 'hipcc --version'"
    KOKKOS_OPTIONS="-DKokkos_ENABLE_HIP=ON -DKokkos_ENABLE_SERIAL=ON -DKokkos_ARCH_VEGA908=ON -DCMAKE_CXX_STANDARD=17 -DCMAKE_BUILD_TYPE=Release"
    kroot="$prefix/kokkos-$KOKKOS_VERSION-hip-compile"
    kokkos_cxx=hipcc
    kk_cxx=hipcc
    ;;
  *)
    kroot="$prefix/kokkos-$KOKKOS_VERSION-openmp"
    ;;
esac
stamp_text="kokkos=$KOKKOS_VERSION trilinos=$TRILINOS_VERSION sha256=$TRILINOS_SHA256 cxx=$(g++ -dumpfullversion)${gpu_release:+ $gpu_release}
kokkos: $KOKKOS_OPTIONS
kokkos-kernels: $KK_OPTIONS"
if [ -f "$kroot/.sphshear-stamp" ] && [ "$(cat "$kroot/.sphshear-stamp")" = "$stamp_text" ] \
   && [ -f "$kroot/lib/cmake/Kokkos/KokkosConfig.cmake" ] \
   && { [ -f "$kroot/lib/cmake/KokkosKernels/KokkosKernelsConfig.cmake" ] || [ -f "$kroot/lib64/cmake/KokkosKernels/KokkosKernelsConfig.cmake" ]; }; then
  say "Kokkos $KOKKOS_VERSION ($variant) and Kokkos Kernels already complete in $kroot"
  echo "$kroot"
  exit 0
fi

say "building Kokkos $KOKKOS_VERSION and Kokkos Kernels from Debian's trilinos $TRILINOS_VERSION source into $kroot"
work=$(mktemp -d "${TMPDIR:-/tmp}/sphshear-kokkos.XXXXXX")
trap 'rm -rf "$work"' EXIT

# The archive address is the one this machine's apt already uses (deb822 .sources or sources.list).
archive=""
for f in /etc/apt/sources.list.d/*.sources; do
  [ -f "$f" ] || continue
  archive=$(awk '
    /^[[:space:]]*$/ { if (deb && main && uri != "") { print uri; exit } deb=0; main=0; uri=""; next }
    /^Types:/ && /deb/ { deb=1 }
    /^URIs:/ { uri=$2 }
    /^Suites:/ { for (i=2;i<=NF;i++) if ($i=="bookworm") main=1 }
    END { if (deb && main && uri != "") print uri }' "$f" | head -n 1)
  [ -n "$archive" ] && break
done
if [ -z "$archive" ] && [ -f /etc/apt/sources.list ]; then
  archive=$(awk '$1=="deb" && $0 ~ / bookworm / { for (i=2;i<=NF;i++) if ($i ~ /^[a-z]+:\/\//) { print $i; exit } }' /etc/apt/sources.list)
fi
[ -n "$archive" ] || die "could not find the Debian archive address in /etc/apt/sources.list.d/*.sources or /etc/apt/sources.list"

mkdir -p "$work/apt/lists/partial" "$work/apt/cache/archives/partial" "$work/src"
echo "deb-src [signed-by=/usr/share/keyrings/debian-archive-keyring.gpg] $archive bookworm main" > "$work/apt/sources.list"
aptopts=(-o "Dir::Etc::SourceList=$work/apt/sources.list" -o "Dir::Etc::SourceParts=/dev/null"
         -o "Dir::State::Lists=$work/apt/lists" -o "Dir::Cache=$work/apt/cache" -o "Debug::NoLocking=1")
# As root, apt downloads as its sandbox user _apt, which must be able to write the download directories
# (as in /var/lib/apt/lists/partial). Hand them to _apt; where _apt cannot reach them (a TMPDIR below a
# private directory), download as root instead of letting apt warn about it.
if [ "$(id -u)" = 0 ]; then
  chmod 755 "$work"
  if id -u _apt >/dev/null 2>&1 \
     && chown _apt:root "$work/apt/lists/partial" "$work/apt/cache/archives/partial" "$work/src" \
     && runuser -u _apt -- test -w "$work/src" 2>/dev/null; then
    :
  else
    aptopts+=(-o "APT::Sandbox::User=root")
  fi
fi
say "fetching the trilinos source index (private apt list)"
apt-get "${aptopts[@]}" update -qq
( cd "$work/src" && apt-get "${aptopts[@]}" source --download-only -qq "trilinos" ) \
  || die "apt-get source trilinos failed"
orig=$(ls "$work"/src/trilinos_"$TRILINOS_VERSION"*.orig.tar.* 2>/dev/null | head -n 1)
[ -n "$orig" ] || die "no trilinos $TRILINOS_VERSION orig tarball was downloaded (found: $(ls "$work/src"))"
got=$(sha256sum "$orig" | cut -d' ' -f1)
[ "$got" = "$TRILINOS_SHA256" ] || die "checksum mismatch for $(basename "$orig"): $got, expected $TRILINOS_SHA256"
say "checksum verified; extracting packages/kokkos and packages/kokkos-kernels"
tar -xf "$orig" -C "$work/src" --wildcards '*/packages/kokkos/*' '*/packages/kokkos-kernels/*'
top=$(find "$work/src" -maxdepth 1 -mindepth 1 -type d | head -n 1)
if [ "$variant" = cuda-compile ]; then
  # Three changes to Kokkos 3.4.1 for a current CUDA (checked with CUDA 13.0):
  # - nvcc_wrapper's default architecture, sm_35, which CUDA 12+ no longer knows (CMake's first test
  #   compile runs before Kokkos' own -arch flag);
  # - Kokkos_Cuda_Half.hpp: half_t to __half is an explicit conversion, which CUDA 13's conversion
  #   functions no longer take implicitly, and CUDA 13 does not declare __half2double (via float: exact);
  # - Kokkos_CudaSpace.cpp, from CUDA 13 on: cudaMemPrefetchAsync takes a cudaMemLocation and flags.
  say "adapting Kokkos $KOKKOS_VERSION to CUDA $nvcc_release (compile checks only)"
  python3 - "$top/packages/kokkos" "${nvcc_release%%.*}" <<'PYEOF' || die "could not adapt the Kokkos source to CUDA $nvcc_release"
import re, sys
root = sys.argv[1]
def edit(path, fn):
    path = f"{root}/{path}"
    with open(path) as f:
        old = f.read()
    new = fn(old)
    if new == old:
        sys.exit(f"{path}: nothing to change (not the Kokkos 3.4.1 source?)")
    with open(path, "w") as f:
        f.write(new)
edit("bin/nvcc_wrapper", lambda s: s.replace('default_arch="sm_35"', 'default_arch="sm_75"'))
def half(s):
    s = s.replace("return __half2double(val);", "return static_cast<double>(__half2float(static_cast<__half>(val)));")
    return re.sub(r"return (__half2[a-z_]+)\(val\);", r"return \1(static_cast<__half>(val));", s)
edit("core/src/Cuda/Kokkos_Cuda_Half.hpp", half)
if int(sys.argv[2]) >= 13:
  edit("core/src/Cuda/Kokkos_CudaSpace.cpp", lambda s: s.replace(
    "CUDA_SAFE_CALL(cudaMemPrefetchAsync(ptr, bytes, space.cuda_device(),",
    "cudaMemLocation location{};\n    location.type = cudaMemLocationTypeDevice;\n"
    "    location.id = space.cuda_device();\n"
    "    CUDA_SAFE_CALL(cudaMemPrefetchAsync(ptr, bytes, location, 0,"))
PYEOF
  kokkos_cxx="$top/packages/kokkos/bin/nvcc_wrapper"
fi

rm -rf "$kroot"
say "configuring and building Kokkos core"
# shellcheck disable=SC2086
install_project Kokkos "$top/packages/kokkos" "$work/build-kokkos" "$kokkos_cxx" $KOKKOS_OPTIONS
if [ "$variant" = cuda-compile ]; then kk_cxx="$kroot/bin/nvcc_wrapper"; fi
say "configuring and building Kokkos Kernels (no explicit instantiation)"
# shellcheck disable=SC2086
install_project "Kokkos Kernels" "$top/packages/kokkos-kernels" "$work/build-kk" "$kk_cxx" -DKokkos_ROOT="$kroot" $KK_OPTIONS
printf '%s' "$stamp_text" > "$kroot/.sphshear-stamp"
say "done: $kroot"
echo "$kroot"
