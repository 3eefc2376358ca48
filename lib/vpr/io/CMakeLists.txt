vpr_add_library(io
  SOURCES
    byte_io.cpp
    descriptor_io.cpp
    stream_codec.cpp
    text_codec.cpp
    hdf5_codec.cpp
  PUBLIC_DEPS vpr::core
  PRIVATE_DEPS HDF5::HDF5 ZLIB::ZLIB
  INTERNAL_HEADERS codecs.hpp little_endian.hpp)
