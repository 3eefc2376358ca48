#include "verify.hpp"

int main(int argc, char** argv) { return vpr::tools::RunVerify(argc, argv); }
