// Everything of the dservo drive protocol (see README.md next to this library).
#pragma once

#include "dservo/protocol/bus_load.hpp"
#include "dservo/protocol/cia402.hpp"
#include "dservo/protocol/controller_od.hpp"
#include "dservo/protocol/cyclic.hpp"
#include "dservo/protocol/e2e.hpp"
#include "dservo/protocol/emcy.hpp"
#include "dservo/protocol/frame.hpp"
#include "dservo/protocol/nmt.hpp"
#include "dservo/protocol/object_dictionary.hpp"
#include "dservo/protocol/sdo.hpp"
#include "dservo/protocol/servo_command.hpp"
#include "dservo/protocol/stream.hpp"
#include "dservo/protocol/system.hpp"
