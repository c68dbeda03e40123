icestab_library(icestab_campaign
  SOURCES campaign.cpp scenario.cpp scenario_outputs.cpp run_execution.cpp frozen_format.cpp
    run_row.cpp journal.cpp manifest.cpp results_store.cpp results_reader.cpp engine.cpp
    dispersions.cpp plant_reader.cpp shard_merge.cpp
  PUBLIC icestab_sim icestab_model icestab_common
  PRIVATE OpenMP::OpenMP_CXX)
# MPI (mpi_engine.hpp): private, so that only this library and the icestab command, which
# define ICESTAB_HAVE_MPI, compile against it; a static library's private link reaches the
# programs that link it.
if(ICESTAB_MPI)
  target_sources(icestab_campaign PRIVATE mpi_engine.cpp)
  target_link_libraries(icestab_campaign PRIVATE MPI::MPI_C)
  # The C API only: OpenMPI's and MPICH's deprecated C++ bindings stay out.
  target_compile_definitions(icestab_campaign PRIVATE ICESTAB_HAVE_MPI=1 OMPI_SKIP_MPICXX=1
                             MPICH_SKIP_MPICXX=1)
endif()
