# Control layer: Riccati solver, servo augmentation, ARS-LQR (issue 3).
# SuiteSparse (KLU, UMFPACK) and LAPACKE are linked here, privately: the linear-algebra
# kernels of the controllers live in this layer.
if(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/riccati.cpp")
  icestab_library(icestab_control
    SOURCES riccati.cpp
    PUBLIC icestab_model
    PRIVATE LAPACKE::LAPACKE SuiteSparse::KLU SuiteSparse::UMFPACK)
endif()
