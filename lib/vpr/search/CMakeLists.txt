# One folder per method; registry.cpp lists them.
vpr_add_library(search
  SOURCES
    metric.cpp
    index.cpp
    index_file.cpp
    build.cpp
    registry.cpp
    protocol.cpp
    bf/bf.cpp
    hbst/hbst.cpp
    lsh/lsh.cpp
    mih/mih.cpp
    bow/vocabulary.cpp
    bow/bow.cpp
  PUBLIC_DEPS vpr::io)
