//! MuJoCo harness for synergait (see issue: sim). Implements [`firmware_bridge::ServoBus`].
