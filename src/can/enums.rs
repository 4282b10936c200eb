//! The protocol's enumerated signals as Rust enums, with the names their DBC value tables must
//! have (checked by [`super::dbc`] when the protocol is built, used by [`super::codec`]).

/// Defines an enum signal's Rust enum with the names its DBC value table must have.
macro_rules! dbc_enum {
    ($(#[$doc:meta])* $name:ident { $($(#[$vdoc:meta])* $variant:ident = $raw:literal $dbc:literal,)+ }) => {
        $(#[$doc])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        pub enum $name {
            $($(#[$vdoc])* $variant = $raw,)+
        }

        impl $name {
            /// The DBC value table, indexed by raw value (checked when the protocol is built).
            pub(crate) const DBC_NAMES: [&'static str; [$($raw),+].len()] = [$($dbc),+];

            /// The value of a raw signal value.
            pub fn from_raw(raw: i64) -> Option<$name> {
                match raw {
                    $($raw => Some($name::$variant),)+
                    _ => None,
                }
            }

            /// Its name in the DBC value table.
            pub fn dbc_name(self) -> &'static str {
                Self::DBC_NAMES[self as usize]
            }
        }

        /// As its DBC name.
        impl serde::Serialize for $name {
            fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
                serializer.serialize_str(self.dbc_name())
            }
        }

        /// From its DBC name.
        impl<'de> serde::Deserialize<'de> for $name {
            fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
                let name = String::deserialize(deserializer)?;
                Self::DBC_NAMES
                    .iter()
                    .position(|n| *n == name)
                    .and_then(|raw| Self::from_raw(raw as i64))
                    .ok_or_else(|| {
                        serde::de::Error::custom(format!(
                            "{name:?} is not one of {:?}",
                            Self::DBC_NAMES
                        ))
                    })
            }
        }
    };
}

dbc_enum! {
    /// The emulator's state (`EMU_HEARTBEAT.State`).
    EmuState {
        /// Starting up.
        Init = 0 "init",
        /// The rotor is levitated.
        Levitated = 1 "levitated",
        /// Levitation lost, the rotor falls toward the auxiliary bearings.
        Falling = 2 "falling",
        /// The rotor runs on its auxiliary bearings.
        OnBearings = 3 "on_bearings",
        /// The rotor coasts down.
        CoastingDown = 4 "coasting_down",
        /// The emulator is in fault.
        Fault = 5 "fault",
    }
}

dbc_enum! {
    /// Why the controller asks for a shutdown (`CTRL_SHUTDOWN.Reason`).
    ShutdownReason {
        /// No reason given.
        None = 0 "none",
        /// Mains power is lost.
        PowerLoss = 1 "power_loss",
        /// The operator asked.
        Operator = 2 "operator",
        /// The controller is in fault.
        Fault = 3 "fault",
    }
}

dbc_enum! {
    /// The controller's state (`CTRL_HEARTBEAT.State`).
    CtrlState {
        /// Starting up.
        Init = 0 "init",
        /// Levitating the rotor.
        Levitating = 1 "levitating",
        /// Shutting down.
        ShuttingDown = 2 "shutting_down",
        /// Stopped.
        Stopped = 3 "stopped",
        /// In fault.
        Fault = 4 "fault",
    }
}
