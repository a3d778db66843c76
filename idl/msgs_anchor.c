/* Anchor translation unit: the idlc output is compiled into helimap_msgs through helimap_idl. */
#include "helimap.h"
