#!/usr/bin/env bash
# Whole-process timing of `pennate dti fit` side by side with DIPY (issue 15 §4),
# pairs run in turn (A B A B ...), each under /usr/bin/time; prints one row per
# run and the medians. An outside reference only: DIPY is never a pennate
# dependency.
#
#   benches/peers/dti_side_by_side.sh METHOD PAIRS PENNATE [PENNATE2]
#
# METHOD: ols, wls (DIPY: dipy_fit_dti --fit_method OLS|WLS --save_metrics fa md
# evec, all-ones mask) or nlls (DIPY: benches/peers/dti_nlls_bench.py, mask
# mean(b0) > 0, on the 128 x 128 x 8 crop). PENNATE: the binary to time
# (`cargo build --release -p pennate` -> target/release/pennate); with
# PENNATE2 the two pennate binaries are paired against each other instead of
# DIPY (before / after a change).
#
# Environment: DTI_BENCH_DIR (default /tmp/dti2-bench) holds dwi.nii.gz,
# dwi.bval, dwi.bvec from /work/shared/peers/dti_bench.py (--out-dir), and for
# nlls crop8/ with the 128 x 128 x 8 crop of it; DIPY_VENV (default
# ~/.cache/pennate-peers/dipy, made by shared/peers/setup.sh). Every output
# folder is made under a fresh temporary directory, removed at the end.
set -euo pipefail
method=${1:?METHOD (ols, wls, nlls)}
pairs=${2:?PAIRS}
a_bin=$(realpath "${3:?PENNATE binary}")
b_bin=${4:+$(realpath "$4")}
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
bench=${DTI_BENCH_DIR:-/tmp/dti2-bench}
venv=${DIPY_VENV:-$HOME/.cache/pennate-peers/dipy}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1

case $method in
ols | wls) data=$bench ;;
nlls) data=$bench/crop8 ;;
*) echo "METHOD must be ols, wls or nlls" >&2; exit 2 ;;
esac
for f in dwi.nii.gz dwi.bval dwi.bvec; do
    [ -f "$data/$f" ] || { echo "$data/$f missing (see the header of this script)" >&2; exit 2; }
done

pennate_cmd() { # $1 = binary, $2 = output folder
    local outputs=FA,MD,V1 extra=()
    [ "$method" = nlls ] && { outputs=FA,MD,V1,V2,V3; extra=(--compress); }
    "$1" dti fit --dwi "$data/dwi.nii.gz" --bval "$data/dwi.bval" --bvec "$data/dwi.bvec" \
        --method "$method" --outputs "$outputs" "${extra[@]}" --out "$2"
}

dipy_cmd() { # $1 = output folder
    mkdir -p "$1"
    cd "$data"
    if [ "$method" = nlls ]; then
        "$venv/bin/python" "$here/dti_nlls_bench.py" dwi.nii.gz "$1"
    else
        [ -f "$work/mask_ones.nii.gz" ] || "$venv/bin/python" -c "
import nibabel as nib, numpy as np, sys
img = nib.load('dwi.nii.gz')
nib.save(nib.Nifti1Image(np.ones(img.shape[:3], np.uint8), img.affine), sys.argv[1])" "$work/mask_ones.nii.gz"
        "$venv/bin/dipy_fit_dti" dwi.nii.gz dwi.bval dwi.bvec "$work/mask_ones.nii.gz" \
            --fit_method "${method^^}" --save_metrics fa md evec --out_dir "$1" --force \
            --log_level WARNING
    fi
}

# one timed run: prints "label wall_s cpu_s max_rss_kB"
timed() { # $1 = label, $2... = command
    local label=$1
    shift
    /usr/bin/time -f "%e %U %S %M" -o "$work/time" "$@" >/dev/null 2>"$work/err" ||
        { cat "$work/err" >&2; exit 1; }
    read -r wall user sys rss <"$work/time"
    echo "$label $wall $(awk -v u="$user" -v s="$sys" 'BEGIN {printf "%.2f", u + s}') $rss"
}

echo "# $method, $pairs pairs, $(getconf _NPROCESSORS_ONLN) cores, load before: $(cut -d' ' -f1-3 /proc/loadavg)"
echo "# run wall_s cpu_s max_rss_kB"
for i in $(seq "$pairs"); do
    timed A bash -c "$(declare -f pennate_cmd); method=$method data=$data; pennate_cmd $a_bin $work/a$i" | tee -a "$work/rows"
    if [ -n "$b_bin" ]; then
        timed B bash -c "$(declare -f pennate_cmd); method=$method data=$data; pennate_cmd $b_bin $work/b$i" | tee -a "$work/rows"
    else
        timed B bash -c "$(declare -f dipy_cmd); method=$method data=$data venv=$venv here=$here work=$work; dipy_cmd $work/b$i" | tee -a "$work/rows"
    fi
    rm -rf "$work/a$i" "$work/b$i"
done
echo "# load after: $(cut -d' ' -f1-3 /proc/loadavg)"
for who in A B; do
    for col in 2 3; do
        grep "^$who " "$work/rows" | cut -d' ' -f$col | sort -g |
            awk -v w=$who -v c=$col '{v[NR]=$1} END {m = NR % 2 ? v[(NR+1)/2] : (v[NR/2]+v[NR/2+1])/2; printf "median %s %s %.3f\n", w, (c==2?"wall":"cpu"), m}'
    done
done
