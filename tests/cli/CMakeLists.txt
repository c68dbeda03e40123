icestab_add_test(NAME cli_test SOURCES cli_test.cpp LIBS icestab_common)
target_compile_definitions(cli_test PRIVATE ICESTAB_EXE="$<TARGET_FILE:icestab>")
add_dependencies(cli_test icestab)

# Every frozen-time design of fig12_cruise recomputed by scipy from the --dump-frozen file. The
# script exits non-zero when any design disagrees or when no design was checked; the test takes
# its exit code (and icestab's), in a folder of its own.
add_test(NAME Cli.FrozenDumpAgreesWithScipy
  COMMAND sh -c "d=$(mktemp -d) && $<TARGET_FILE:icestab> simulate campaigns/paper/fig12_cruise.toml --out \"$d\" --dump-frozen \"$d/frozen.jsonl\" > /dev/null && /usr/bin/python3 tools/check_frozen_dump.py \"$d/frozen.jsonl\"; rc=$?; rm -rf \"$d\"; exit $rc"
  WORKING_DIRECTORY "${PROJECT_SOURCE_DIR}")

# Every output of the paper's scenario files and of the fig13 and controller_comparison
# campaigns (per CSV column, per summary.json key, frozen.bin whole) against the digests
# committed in tests/reference/output_digests.json (tools/output_digests.py).
add_test(NAME Outputs.DigestsUnchanged
  COMMAND /usr/bin/python3 tools/output_digests.py --icestab $<TARGET_FILE:icestab>
          --check tests/reference/output_digests.json
  WORKING_DIRECTORY "${PROJECT_SOURCE_DIR}")

# Shards and merge (issue 17): end to end through the icestab command, and the engine's
# interrupted shard.
icestab_add_test(NAME distributed_test SOURCES distributed_test.cpp LIBS icestab_campaign)
target_compile_definitions(distributed_test PRIVATE ICESTAB_EXE="$<TARGET_FILE:icestab>")
add_dependencies(distributed_test icestab)

# mpirun -n P icestab run (issue 17), with the MPI build only.
if(ICESTAB_MPI)
  icestab_add_test(NAME mpi_test SOURCES mpi_test.cpp LIBS icestab_campaign)
  target_compile_definitions(mpi_test PRIVATE ICESTAB_EXE="$<TARGET_FILE:icestab>"
                             ICESTAB_MPIEXEC="${MPIEXEC_EXECUTABLE}")
  add_dependencies(mpi_test icestab)
endif()

# icestab export (issue 18 item 4): a small store as HDF5, read back with h5py against runs.csv,
# frozen.bin and manifest.json; the document's example; damaged and incomplete stores refused.
add_test(NAME Cli.ExportHdf5AgreesWithTheStore
  COMMAND bash "${CMAKE_CURRENT_SOURCE_DIR}/export_test.sh" "$<TARGET_FILE:icestab>"
  WORKING_DIRECTORY "${PROJECT_SOURCE_DIR}")

# The controller comparison's J/J* (issue 16 item 3) through icestab run and report: on
# tests/cli/data/optimal_gap_small.toml (ARS-LQR, LTV-MPC, AN-NDI with analysis.optimal_bound)
# comparison_optimal.csv against runs.csv, the tables of report.md and index.html; a run whose
# J* is above its J named as a bug.
icestab_add_test(NAME optimal_gap_report_test SOURCES optimal_gap_report_test.cpp LIBS icestab_common)
target_compile_definitions(optimal_gap_report_test PRIVATE ICESTAB_EXE="$<TARGET_FILE:icestab>")
add_dependencies(optimal_gap_report_test icestab)
