# Sourced by the GPU run scripts (gpu_benchmarks.sh, compare_sim_gpu.sh). `step NAME SECONDS COMMAND...` runs
# COMMAND in the current folder under a time limit, if NAME is one of $steps (" name1 name2 ... "), keeps its
# output in $out/NAME.txt and shows its exit status and last lines: a slow step cannot starve the rest.
step() {
    local name=$1 limit=$2
    shift 2
    [[ $steps == *" $name "* ]] || return 0
    echo "== $name (limit ${limit} s, in $PWD): $*"
    timeout "$limit" "$@" >"$out/$name.txt" 2>&1
    echo "   exit $? ; last lines:"
    tail -n 12 "$out/$name.txt" | sed 's/^/   /'
}
