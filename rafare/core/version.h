#pragma once
// The code version of this build: the git revision of the source tree when
// CMake configured it ("unknown" outside a git checkout). Distributed runs
// compare it between ranks.
namespace rafare {

const char* git_revision();

}  // namespace rafare
