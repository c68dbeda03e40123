# icestab export: a results store as one HDF5 file (Debian libhdf5-dev, the C API, serial).
icestab_library(icestab_export
  SOURCES hdf5_export.cpp
  PUBLIC icestab_campaign
  PRIVATE HDF5::HDF5)
