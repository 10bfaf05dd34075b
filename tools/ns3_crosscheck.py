"""Cross-check the its_g5 link model against a packet-level IEEE 802.11p simulation in ns-3.

An OPTIONAL standalone tool, never a dependency of the project: it drives ns-3 (GPL-2) from the
PyPI `ns3` wheel as an external program through its Python bindings; no ns-3 code is copied or
translated here (the small C++ below is ours and only calls ns-3's public API).

    pip install ns3 numpy matplotlib        # ~3 min, ~520 MB; cppyy builds from source (needs g++)
    python tools/ns3_crosscheck.py --json OUT.json [--seconds S] [--quick] [--png FILE]

What it simulates. A straight line of `--line-m` metres (2 km by default) with vehicles equally
spaced at the load's density, static (no SUMO), every one broadcasting `payload_bytes` packets at
`rate_hz` (periodic with a random phase and a +-5 % uniform jitter on every interval, so that no
two senders stay locked in step). Two loads by default: 60 veh/km at 10 Hz and 120 veh/km at
25 Hz, 190-byte payloads. Only receivers within `--centre-m` of the line's centre are measured,
against senders up to 500 m away, so every measured link has at least ~450 m of traffic beyond it
(edge effects small; the sensing range is ~290 m at the median path loss).

What it measures (counted in C++ callbacks so the Python side stays out of the event loop):
- PDR(d): for each (sender, central receiver) pair, packets the receiver's WifiNetDevice passed up
  over packets the sender generated in the measurement window, pooled over pairs in 25 m distance
  bins 0..500 m (`distance_m` is the mean pair distance of each bin). Losses are also broken down by
  ns-3's PhyRxDrop reasons plus payload decode errors (RxError); what is left (frames the channel
  discarded below its RxSensitivity cut-off) is "BELOW_RX_SENSITIVITY".
- CBR: the share of the window the central receivers' PHY state is not IDLE, i.e. CCA_BUSY + RX +
  TX, from WifiPhyStateHelper's "State" trace (mean over the central receivers). RX is a frame
  locked onto (preamble detected, from the payload on); CCA_BUSY is its preamble and header, and any
  time the sum of all in-band signals (not one frame alone) is above CcaSensitivity, -85 dBm (ETSI
  TS 102 687's CBR threshold). `cbr_excl_own_tx` leaves the receiver's own TX time out.

ns-3 setup (recorded in the JSON's "ns3_setup", read back from the objects after installation):
- Propagation: ThreeLogDistancePropagationLossModel fitted exactly to the model's median path loss.
  The model (WINNER+ B1 LOS with a free-space floor, Sepulcre et al., IEEE TVT 2022) is, with 1 m
  effective antenna heights, free space 20 log10 d + 47.84 dB at 5.89 GHz up to ~81 m (the 22.7
  log10 d branch is never above free space) and 40 log10 d + 7.56 + 2.7 log10 5.89 beyond: that is
  exponent 2 from Distance0 = 1 m with ReferenceLoss = free space at 1 m, exponent 4 beyond the
  crossing Distance1 = 10^((47.84 - 9.64) / 20) ~ 81.3 m, and Distance2 out of reach (exponent 4
  too). ns-3 has no WINNER+ B1 model; the 3GPP V2V highway model it has is TR 37.885's, not the
  one the analytical model uses.
- Shadowing: RandomPropagationLossModel chained after it with NormalRandomVariable (mean 0,
  variance 9 dB^2, i.e. sigma 3 dB): a fresh draw for every frame on every link, independent in
  time and between links (no correlation), which is what the model's per-packet sensing
  probability assumes too. No fast fading (no Nakagami), as in the model.
- PHY: YansWifiPhy / YansWifiChannel, WIFI_STANDARD_80211p, channel 178 (5.89 GHz), 10 MHz;
  23 dBm, 0 dB antenna gains; RxNoiseFigure 9 dB so the noise is -104 + 9 = -95 dBm in 10 MHz.
  The model's -85 dBm sensing threshold is set as ThresholdPreambleDetectionModel MinimumRssi
  (frames weaker than that are never locked onto; SNR Threshold left at its 4 dB default), as
  CcaSensitivity (which ns-3 applies to the aggregate energy whenever a Wi-Fi frame is on the air)
  and as CcaEdThreshold (used only for energy that is not a Wi-Fi frame, so it never acts here: a
  run with its -62 dBm default gave identical counts). RxSensitivity is set to -105 dBm, not -85:
  YansWifiChannel discards frames below RxSensitivity - 3 dB (its per-20-MHz normalisation) before
  they reach the PHY, so -85 would drop them from the interference as well; at -105 everything down
  to -108 dBm (13 dB under the noise) still adds to the SINR and to the CCA energy.
- Error model: NistErrorRateModel (the model uses Goubet et al.'s frame error curve instead).
  No frame capture model: once a PHY has locked onto a preamble, later frames are interference.
- Rate: ConstantRateWifiManager, OfdmRate6MbpsBW10MHz for data, control and broadcast
  (NonUnicastMode: otherwise ns-3 would send broadcasts at the lowest basic rate, 3 Mb/s).
- MAC: AdhocWifiMac without QoS (DCF, AIFSN 2, CWmin 15 for broadcast, 13 us slot: DIFS 58 us),
  packets handed to WifiNetDevice::Send (EtherType 0x88DC), so a frame is payload + 8 (LLC/SNAP) +
  24 (MAC header) + 4 (FCS) bytes; the model adds 30 header bytes. Queue: WifiMacQueue, 500
  packets, 500 ms MaxDelay (defaults).

Why the two will differ, by construction: ns-3 sums the interference of every concurrent frame
(aggregate, time-varying SINR over the frame) where the model takes one interferer at a time; its
NIST bit-error model and 4 dB preamble-detection SNR are not the model's frame error curve; the
energy of several weak frames together makes CCA busy in ns-3 but not in the model, which counts
one sensed frame at a time; the model's CBR is a fit (P-35) to another simulator's; ns-3's frames are
6 bytes longer than the model's and take 348 us on air, not 333 us.

Cost: ~20 s CPU for the light load and ~160 s for the heavy one at the defaults (10 s measured,
2 km), plus 10-20 s to import ns-3; `--quick` (2 s, 1.6 km) takes under a minute.

If the project's model imports (`v2v_controller.its_g5.link_curve`, needs numpy and scipy), its
PDR and CBR for the same inputs go into the JSON beside ns-3's ("model_pdr", "model_cbr");
otherwise that is skipped with a message. `--png` draws PDR against distance for both.
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import json
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

SPEED_OF_LIGHT_MPS = 299_792_458.0
CARRIER_HZ = 5.89e9  # ITS-G5 channel 178, the control channel
CHANNEL_NUMBER = 178
CHANNEL_WIDTH_MHZ = 10
TX_POWER_DBM = 23.0
SENSING_DBM = -85.0  # the model's sensing threshold and ETSI's CBR threshold
NOISE_FIGURE_DB = 9.0  # -104 dBm thermal in 10 MHz + 9 dB = the model's -95 dBm
RX_SENSITIVITY_DBM = -105.0  # Yans' drop floor (minus 3 dB for 10 MHz): keeps weak frames as interference
PREAMBLE_SNR_DB = 4.0  # ThresholdPreambleDetectionModel's default, kept
SHADOWING_SIGMA_DB = 3.0
ANTENNA_HEIGHT_M = 1.5
EFFECTIVE_HEIGHT_M = 1.0  # antenna 1.5 m minus the 0.5 m environment height (TR 36.885)
WIFI_MODE = "OfdmRate6MbpsBW10MHz"
ETHERTYPE = 0x88DC  # WSMP's EtherType: any value works, no protocol handler is installed
PAYLOAD_BYTES = 190
JITTER = 0.05  # each interval is (1 +- 5 %) / rate_hz, uniform
BIN_M = 25.0
MAX_DISTANCE_M = 500.0
REPORT_DISTANCES_M = (50.0, 100.0, 200.0, 300.0)


@dataclass(frozen=True)
class Load:
    density_veh_per_km: float
    rate_hz: float
    payload_bytes: int = PAYLOAD_BYTES


LOADS = (Load(60.0, 10.0), Load(120.0, 25.0))


def fitted_path_loss() -> dict[str, float]:
    """ThreeLogDistance parameters equal to the model's median path loss (see the docstring)."""
    fspl_1m_db = 20.0 * math.log10(4.0 * math.pi * CARRIER_HZ / SPEED_OF_LIGHT_MPS)
    # Beyond the breakpoint: 40 log10 d + 7.56 - 2 * 17.3 log10 h' + 2.7 log10 f_GHz.
    far_intercept_db = 7.56 - 2.0 * 17.3 * math.log10(EFFECTIVE_HEIGHT_M) + 2.7 * math.log10(CARRIER_HZ / 1e9)
    # Free space meets the 40 log10 d law where 20 log10 d1 = fspl_1m - far_intercept.
    crossing_m = 10.0 ** ((fspl_1m_db - far_intercept_db) / 20.0)
    return {
        "ReferenceLoss": fspl_1m_db,
        "Distance0": 1.0,
        "Exponent0": 2.0,
        "Distance1": crossing_m,
        "Exponent1": 4.0,
        "Distance2": 1.0e6,  # never reached: the third segment is unused
        "Exponent2": 4.0,
    }


def median_path_loss_db(distance_m: float) -> float:
    """The model's median path loss as this tool reads it (free space floor, 40 log d beyond)."""
    p = fitted_path_loss()
    d = max(distance_m, 1.0)
    if d <= p["Distance1"]:
        return p["ReferenceLoss"] + 20.0 * math.log10(d)
    return p["ReferenceLoss"] + 20.0 * math.log10(p["Distance1"]) + 40.0 * math.log10(d / p["Distance1"])


# The simulation's C++ side: building the scenario, generating traffic (a Python callable cannot be
# scheduled in ns-3's event loop) and counting in trace callbacks (millions of events per run).
CPP = r"""
#include "ns3/core-module.h"
#include "ns3/mobility-module.h"
#include "ns3/network-module.h"
#include "ns3/propagation-module.h"
#include "ns3/wifi-module.h"

#include <cmath>
#include <cstring>
#include <map>
#include <sstream>
#include <string>
#include <vector>

namespace ns3crosscheck
{
using namespace ns3;

const int kReasons = int(SIGNAL_DETECTION_ABORTED_BY_TX) + 1;  // the last WifiPhyRxfailureReason in 3.44
const int kStates = 8;    // > the number of WifiPhyState values
const uint32_t kMagic = 0x5EC0C4EC;

struct Config
{
    uint32_t nodes = 0;
    double spacingM = 0;
    double heightM = 1.5;
    std::vector<int> receivers;  // node indices that are measured
    double rateHz = 10;
    double jitter = 0.05;
    double startS = 0;    // measurement window [startS, endS)
    double endS = 0;
    double drainS = 0.1;  // run on after endS so frames generated before it can arrive
    uint32_t payloadBytes = 190;
    double txPowerDbm = 23;
    double rxSensitivityDbm = -101;
    double ccaEdDbm = -62;
    double ccaSensitivityDbm = -82;
    double pdMinRssiDbm = -82;
    double pdSnrDb = 4;
    double noiseFigureDb = 7;
    double refLossDb = 46.68, d0 = 1, d1 = 200, d2 = 500, n0 = 1.9, n1 = 3.8, n2 = 3.8;
    double shadowSigmaDb = 0;
    std::string channelSettings = "{178, 10, BAND_5GHZ, 0}";
    std::string mode = "OfdmRate6MbpsBW10MHz";
    uint16_t ethertype = 0x88DC;
    uint32_t seed = 1;
    uint32_t run = 1;
};

struct Stamp
{
    uint32_t magic;
    uint32_t sender;
    double generatedS;
};

Config g_cfg;
std::vector<Ptr<WifiNetDevice>> g_devs;
std::vector<int> g_slotOf;
Ptr<UniformRandomVariable> g_uni;
std::vector<unsigned long long> g_generated, g_transmitted;  // per node
std::vector<unsigned long long> g_received, g_decodeErrors;  // slot * nodes + sender
std::vector<unsigned long long> g_drops;                     // (slot * nodes + sender) * kReasons + reason
std::vector<double> g_stateS;                                // slot * kStates + state
std::vector<double> g_lastEndS;                              // per slot: end of the last logged period
double g_txAirS = 0;
unsigned long long g_txFrames = 0;
std::map<std::string, std::string> g_setup;

bool
InWindow(double t)
{
    return t >= g_cfg.startS && t < g_cfg.endS;
}

void
SendOne(uint32_t i)
{
    double now = Simulator::Now().GetSeconds();
    std::vector<uint8_t> buf(g_cfg.payloadBytes, 0);
    Stamp s{kMagic, i, now};
    std::memcpy(buf.data(), &s, std::min<size_t>(sizeof s, buf.size()));
    if (InWindow(now))
    {
        g_generated[i]++;
    }
    g_devs[i]->Send(Create<Packet>(buf.data(), g_cfg.payloadBytes), Mac48Address::GetBroadcast(),
                    g_cfg.ethertype);
    double next = (1.0 + g_cfg.jitter * (2.0 * g_uni->GetValue() - 1.0)) / g_cfg.rateHz;
    Simulator::Schedule(Seconds(next), &SendOne, i);
}

// Find our stamp in a packet that may or may not still carry the MAC header and LLC/SNAP header.
bool
ReadStamp(Ptr<const Packet> p, Stamp& out)
{
    uint8_t buf[96];
    uint32_t n = p->CopyData(buf, std::min<uint32_t>(sizeof buf, p->GetSize()));
    for (uint32_t off = 0; off + sizeof(Stamp) <= n; off += 2)
    {
        Stamp s;
        std::memcpy(&s, buf + off, sizeof s);
        if (s.magic == kMagic && s.sender < g_cfg.nodes)
        {
            out = s;
            return true;
        }
    }
    return false;
}

bool
OnRx(uint32_t node, Ptr<NetDevice>, Ptr<const Packet> p, uint16_t, const Address&)
{
    int slot = g_slotOf[node];
    Stamp s;
    if (slot >= 0 && ReadStamp(p, s) && InWindow(s.generatedS))
    {
        g_received[size_t(slot) * g_cfg.nodes + s.sender]++;
    }
    return true;
}

void
OnDrop(uint32_t slot, Ptr<const Packet> p, WifiPhyRxfailureReason reason)
{
    Stamp s;
    if (ReadStamp(p, s) && InWindow(s.generatedS))
    {
        int r = int(reason) < kReasons ? int(reason) : 0;  // a reason newer than this list: UNKNOWN
        g_drops[(size_t(slot) * g_cfg.nodes + s.sender) * kReasons + r]++;
    }
}

void
OnRxError(uint32_t slot, Ptr<const Packet> p, double)
{
    Stamp s;
    if (ReadStamp(p, s) && InWindow(s.generatedS))
    {
        g_decodeErrors[size_t(slot) * g_cfg.nodes + s.sender]++;
    }
}

void
AddState(uint32_t slot, double startS, double endS, int state)
{
    double a = std::max(startS, g_cfg.startS);
    double b = std::min(endS, g_cfg.endS);
    if (b > a)
    {
        g_stateS[size_t(slot) * kStates + std::min(state, kStates - 1)] += b - a;
    }
}

void
OnState(uint32_t slot, Time start, Time duration, WifiPhyState state)
{
    double a = start.GetSeconds();
    double b = a + duration.GetSeconds();
    AddState(slot, a, b, int(state));
    g_lastEndS[slot] = std::max(g_lastEndS[slot], b);
    if (state == WifiPhyState::TX)
    {
        g_txAirS += duration.GetSeconds();
        g_txFrames++;
    }
}

void
OnTx(uint32_t node, Ptr<const Packet>, double)
{
    if (InWindow(Simulator::Now().GetSeconds()))
    {
        g_transmitted[node]++;
    }
}

std::string
Attr(Ptr<Object> o, const std::string& name)
{
    // GetAttribute on an attribute that cannot be read is fatal in ns-3: look before reading.
    TypeId::AttributeInformation info;
    if (!o->GetInstanceTypeId().LookupAttributeByName(name, &info, true) ||
        info.supportLevel == TypeId::SupportLevel::OBSOLETE)
    {
        return "(no such attribute)";
    }
    if (!(info.flags & TypeId::ATTR_GET) || !info.accessor->HasGetter())
    {
        return "(write-only; TypeId default " + info.initialValue->SerializeToString(info.checker) + ")";
    }
    StringValue v;
    o->GetAttribute(name, v);
    return v.Get();
}

void
Record(const std::string& prefix, Ptr<Object> o, const std::vector<std::string>& names)
{
    g_setup[prefix + "type"] = o->GetInstanceTypeId().GetName();
    for (const auto& n : names)
    {
        g_setup[prefix + n] = Attr(o, n);
    }
}

void
RunOnce(const Config& cfg)
{
    g_cfg = cfg;
    const size_t n = cfg.nodes, slots = cfg.receivers.size();
    g_generated.assign(n, 0);
    g_transmitted.assign(n, 0);
    g_received.assign(slots * n, 0);
    g_decodeErrors.assign(slots * n, 0);
    g_drops.assign(slots * n * kReasons, 0);
    g_stateS.assign(slots * kStates, 0.0);
    g_lastEndS.assign(slots, 0.0);
    g_txAirS = 0;
    g_txFrames = 0;
    g_setup.clear();
    g_slotOf.assign(n, -1);
    for (size_t k = 0; k < slots; ++k)
    {
        g_slotOf[cfg.receivers[k]] = int(k);
    }

    RngSeedManager::SetSeed(cfg.seed);
    RngSeedManager::SetRun(cfg.run);

    NodeContainer nodes;
    nodes.Create(n);
    Ptr<ListPositionAllocator> positions = CreateObject<ListPositionAllocator>();
    for (size_t i = 0; i < n; ++i)
    {
        positions->Add(Vector(double(i) * cfg.spacingM, 0.0, cfg.heightM));
    }
    MobilityHelper mobility;
    mobility.SetPositionAllocator(positions);
    mobility.SetMobilityModel("ns3::ConstantPositionMobilityModel");
    mobility.Install(nodes);

    Ptr<ThreeLogDistancePropagationLossModel> pathLoss =
        CreateObject<ThreeLogDistancePropagationLossModel>();
    pathLoss->SetAttribute("ReferenceLoss", DoubleValue(cfg.refLossDb));
    pathLoss->SetAttribute("Distance0", DoubleValue(cfg.d0));
    pathLoss->SetAttribute("Distance1", DoubleValue(cfg.d1));
    pathLoss->SetAttribute("Distance2", DoubleValue(cfg.d2));
    pathLoss->SetAttribute("Exponent0", DoubleValue(cfg.n0));
    pathLoss->SetAttribute("Exponent1", DoubleValue(cfg.n1));
    pathLoss->SetAttribute("Exponent2", DoubleValue(cfg.n2));
    Ptr<NormalRandomVariable> shadow = CreateObject<NormalRandomVariable>();
    shadow->SetAttribute("Mean", DoubleValue(0.0));
    shadow->SetAttribute("Variance", DoubleValue(cfg.shadowSigmaDb * cfg.shadowSigmaDb));
    Ptr<RandomPropagationLossModel> shadowing = CreateObject<RandomPropagationLossModel>();
    shadowing->SetAttribute("Variable", PointerValue(shadow));
    pathLoss->SetNext(shadowing);
    Ptr<YansWifiChannel> channel = CreateObject<YansWifiChannel>();
    channel->SetPropagationLossModel(pathLoss);
    Ptr<ConstantSpeedPropagationDelayModel> delay = CreateObject<ConstantSpeedPropagationDelayModel>();
    channel->SetPropagationDelayModel(delay);

    YansWifiPhyHelper phy;
    phy.SetChannel(channel);
    phy.Set("ChannelSettings", StringValue(cfg.channelSettings));
    phy.Set("TxPowerStart", DoubleValue(cfg.txPowerDbm));
    phy.Set("TxPowerEnd", DoubleValue(cfg.txPowerDbm));
    phy.Set("TxPowerLevels", UintegerValue(1));
    phy.Set("TxGain", DoubleValue(0.0));
    phy.Set("RxGain", DoubleValue(0.0));
    phy.Set("RxSensitivity", DoubleValue(cfg.rxSensitivityDbm));
    phy.Set("CcaEdThreshold", DoubleValue(cfg.ccaEdDbm));
    phy.Set("CcaSensitivity", DoubleValue(cfg.ccaSensitivityDbm));
    phy.Set("RxNoiseFigure", DoubleValue(cfg.noiseFigureDb));
    phy.SetErrorRateModel("ns3::NistErrorRateModel");
    phy.SetPreambleDetectionModel("ns3::ThresholdPreambleDetectionModel",
                                  "Threshold", DoubleValue(cfg.pdSnrDb),
                                  "MinimumRssi", DoubleValue(cfg.pdMinRssiDbm));

    WifiHelper wifi;
    wifi.SetStandard(WIFI_STANDARD_80211p);
    wifi.SetRemoteStationManager("ns3::ConstantRateWifiManager",
                                 "DataMode", StringValue(cfg.mode),
                                 "ControlMode", StringValue(cfg.mode),
                                 "NonUnicastMode", StringValue(cfg.mode));
    WifiMacHelper mac;
    mac.SetType("ns3::AdhocWifiMac");
    NetDeviceContainer devices = wifi.Install(phy, mac, nodes);

    g_devs.clear();
    g_uni = CreateObject<UniformRandomVariable>();
    for (size_t i = 0; i < n; ++i)
    {
        Ptr<WifiNetDevice> dev = DynamicCast<WifiNetDevice>(devices.Get(i));
        g_devs.push_back(dev);
        dev->SetReceiveCallback(MakeBoundCallback(&OnRx, uint32_t(i)));
        dev->GetPhy()->TraceConnectWithoutContext("PhyTxBegin", MakeBoundCallback(&OnTx, uint32_t(i)));
        int slot = g_slotOf[i];
        if (slot >= 0)
        {
            Ptr<WifiPhy> p = dev->GetPhy();
            p->TraceConnectWithoutContext("PhyRxDrop", MakeBoundCallback(&OnDrop, uint32_t(slot)));
            p->GetState()->TraceConnectWithoutContext("RxError",
                                                      MakeBoundCallback(&OnRxError, uint32_t(slot)));
            p->GetState()->TraceConnectWithoutContext("State",
                                                      MakeBoundCallback(&OnState, uint32_t(slot)));
        }
        // A random phase within the first period for every sender.
        Simulator::Schedule(Seconds(g_uni->GetValue() / cfg.rateHz), &SendOne, uint32_t(i));
    }

    // What was actually installed, read back from the objects of the first device.
    Ptr<WifiNetDevice> dev0 = g_devs[0];
    Ptr<WifiPhy> phy0 = dev0->GetPhy();
    Record("phy.", phy0, {"TxPowerStart", "TxPowerEnd", "TxGain", "RxGain",
                          "RxSensitivity", "CcaEdThreshold", "CcaSensitivity", "RxNoiseFigure",
                          "Sifs", "Slot"});
    g_setup["phy.frequency_mhz"] = std::to_string(phy0->GetFrequency());
    g_setup["phy.channel_width_mhz"] = std::to_string(phy0->GetChannelWidth());
    g_setup["phy.channel_number"] = std::to_string(int(phy0->GetChannelNumber()));
    PointerValue pd;
    phy0->GetAttribute("PreambleDetectionModel", pd);
    if (pd.Get<Object>())
    {
        Record("phy.preamble_detection.", pd.Get<Object>(), {"Threshold", "MinimumRssi"});
    }
    PointerValue fc;
    phy0->GetAttribute("FrameCaptureModel", fc);
    g_setup["phy.frame_capture.type"] = fc.Get<Object>() ? fc.Get<Object>()->GetInstanceTypeId().GetName()
                                                         : std::string("none");
    Record("channel.path_loss.", pathLoss,
           {"ReferenceLoss", "Distance0", "Distance1", "Distance2", "Exponent0", "Exponent1", "Exponent2"});
    Record("channel.shadowing.", shadowing, {});
    Record("channel.shadowing.variable.", shadow, {"Mean", "Variance", "Bound"});
    Record("channel.delay.", delay, {"Speed"});
    Record("station_manager.", dev0->GetRemoteStationManager(),
           {"DataMode", "ControlMode", "NonUnicastMode"});
    Ptr<WifiMac> mac0 = dev0->GetMac();
    g_setup["mac.type"] = mac0->GetInstanceTypeId().GetName();
    g_setup["mac.qos_supported"] = mac0->GetQosSupported() ? "true" : "false";
    Ptr<Txop> txop = mac0->GetTxop();
    Record("mac.txop.", txop, {"MinCws", "MaxCws", "Aifsns"});
    Record("mac.queue.", txop->GetWifiMacQueue(), {"MaxSize", "MaxDelay"});

    Simulator::Stop(Seconds(cfg.endS + cfg.drainS));
    Simulator::Run();
    // The period in progress when the simulation stopped has not been logged yet: its state is the
    // PHY's current one, and it began where the last logged period ended.
    for (size_t k = 0; k < slots; ++k)
    {
        if (g_lastEndS[k] < cfg.endS)
        {
            WifiPhyState st = g_devs[cfg.receivers[k]]->GetPhy()->GetState()->GetState();
            AddState(uint32_t(k), g_lastEndS[k], cfg.endS, int(st));
        }
    }
    Simulator::Destroy();
    g_devs.clear();
    g_uni = nullptr;
}

std::string
ReasonName(int r)
{
    if (r <= int(UNKNOWN) || r >= kReasons)
    {
        return "UNKNOWN";  // ns-3's operator<< is fatal on UNKNOWN
    }
    std::ostringstream os;
    os << WifiPhyRxfailureReason(r);
    return os.str();
}

}  // namespace ns3crosscheck
"""


def import_ns3() -> tuple[Any, Any]:
    """`ns` and `cppyy`, or exit 2 with one line saying how to install them."""
    try:
        from ns import ns  # the PyPI `ns3` wheel's bindings; 8-20 s to import
    except ImportError as exc:
        print(
            f"ns3_crosscheck: ns-3's Python bindings are not importable ({exc}); "
            "install them with `pip install ns3` (needs a C++ compiler, ~3 min, ~520 MB)",
            file=sys.stderr,
        )
        raise SystemExit(2) from exc
    import cppyy

    return ns, cppyy


def import_model() -> Any | None:
    """The project's link model, or None (with a message) where it does not import."""
    try:
        from v2v_controller import its_g5
    except ImportError:
        root = str(Path(__file__).resolve().parents[1])
        if root not in sys.path:
            sys.path.insert(0, root)
        try:
            from v2v_controller import its_g5
        except ImportError as exc:
            print(f"ns3_crosscheck: model comparison skipped: {exc}", file=sys.stderr)
            return None
    if not hasattr(its_g5, "link_curve") or not hasattr(its_g5, "RadioConfig"):
        print("ns3_crosscheck: model comparison skipped: its_g5 has no link_curve yet", file=sys.stderr)
        return None
    return its_g5


def centre_receivers(nodes: int, spacing_m: float, centre_m: float) -> list[int]:
    """Indices of the nodes within `centre_m` of the line's centre."""
    middle_m = 0.5 * (nodes - 1) * spacing_m
    return [i for i in range(nodes) if abs(i * spacing_m - middle_m) <= centre_m + 1e-9]


def simulate(
    cppyy: Any,
    load: Load,
    *,
    seconds: float,
    warmup_s: float,
    line_m: float,
    centre_m: float,
    seed: int,
) -> dict[str, Any]:
    """Run one load in ns-3 and reduce its counters to PDR(d) and CBR."""
    x = cppyy.gbl.ns3crosscheck
    spacing_m = 1000.0 / load.density_veh_per_km
    nodes = round(line_m / spacing_m) + 1
    receivers = centre_receivers(nodes, spacing_m, centre_m)
    loss = fitted_path_loss()
    cfg = x.Config()
    cfg.nodes = nodes
    cfg.spacingM = spacing_m
    cfg.heightM = ANTENNA_HEIGHT_M
    cfg.receivers = cppyy.gbl.std.vector["int"](receivers)
    cfg.rateHz = load.rate_hz
    cfg.jitter = JITTER
    cfg.startS = warmup_s
    cfg.endS = warmup_s + seconds
    cfg.drainS = 0.1
    cfg.payloadBytes = load.payload_bytes
    cfg.txPowerDbm = TX_POWER_DBM
    cfg.rxSensitivityDbm = RX_SENSITIVITY_DBM
    cfg.ccaEdDbm = SENSING_DBM
    cfg.ccaSensitivityDbm = SENSING_DBM
    cfg.pdMinRssiDbm = SENSING_DBM
    cfg.pdSnrDb = PREAMBLE_SNR_DB
    cfg.noiseFigureDb = NOISE_FIGURE_DB
    cfg.refLossDb = loss["ReferenceLoss"]
    cfg.d0, cfg.d1, cfg.d2 = loss["Distance0"], loss["Distance1"], loss["Distance2"]
    cfg.n0, cfg.n1, cfg.n2 = loss["Exponent0"], loss["Exponent1"], loss["Exponent2"]
    cfg.shadowSigmaDb = SHADOWING_SIGMA_DB
    cfg.channelSettings = f"{{{CHANNEL_NUMBER}, {CHANNEL_WIDTH_MHZ}, BAND_5GHZ, 0}}"
    cfg.mode = WIFI_MODE
    cfg.ethertype = ETHERTYPE
    cfg.seed = seed
    cfg.run = 1

    cpu0, wall0 = time.process_time(), time.perf_counter()
    x.RunOnce(cfg)
    cpu_s, wall_s = time.process_time() - cpu0, time.perf_counter() - wall0

    slots = len(receivers)
    reasons, states = int(x.kReasons), int(x.kStates)
    generated = np.array(list(x.g_generated), dtype=float)
    transmitted = np.array(list(x.g_transmitted), dtype=float)
    received = np.array(list(x.g_received), dtype=float).reshape(slots, nodes)
    decode_errors = np.array(list(x.g_decodeErrors), dtype=float).reshape(slots, nodes)
    drops = np.array(list(x.g_drops), dtype=float).reshape(slots, nodes, reasons)
    state_s = np.array(list(x.g_stateS), dtype=float).reshape(slots, states)
    setup = {str(kv.first): str(kv.second) for kv in x.g_setup}

    # Pairs (central receiver, sender) by distance, pooled into 25 m bins.
    positions_m = np.arange(nodes) * spacing_m
    pair_m = np.abs(positions_m[None, :] - positions_m[np.array(receivers)][:, None])
    edges_m = np.arange(0.0, MAX_DISTANCE_M + BIN_M, BIN_M)
    sent = np.broadcast_to(generated[None, :], pair_m.shape)
    reason_names = [str(x.ReasonName(r)) for r in range(reasons)]
    distance_m, pdr, packets_per_bin, losses = [], [], [], []
    for lo, hi in itertools.pairwise(edges_m):
        in_bin = (pair_m > 0.0) & (pair_m >= lo) & (pair_m < hi)
        n_sent = float(sent[in_bin].sum())
        if n_sent == 0.0:
            continue  # no pair at this distance (e.g. 0-25 m bins at low density hold one or none)
        distance_m.append(float((pair_m[in_bin] * sent[in_bin]).sum() / n_sent))
        n_rx = float(received[in_bin].sum())
        pdr.append(n_rx / n_sent)
        packets_per_bin.append(int(n_sent))
        by_reason = drops[in_bin].sum(axis=0)
        share = {reason_names[r]: float(by_reason[r]) / n_sent for r in range(reasons) if by_reason[r] > 0}
        share["PAYLOAD_DECODE_ERROR"] = float(decode_errors[in_bin].sum()) / n_sent
        # What neither arrived nor was dropped with a reason never reached the PHY: below Yans'
        # RxSensitivity floor (its drops for a weak preamble are PREAMBLE_DETECT_FAILURE above).
        share["BELOW_RX_SENSITIVITY"] = max(0.0, 1.0 - n_rx / n_sent - sum(share.values()))
        losses.append(share)

    window_s = seconds
    busy_s = state_s[:, 1] + state_s[:, 2] + state_s[:, 3]  # CCA_BUSY + TX + RX
    coverage = state_s.sum(axis=1) / window_s  # ~1 if every instant was logged once
    cbr = busy_s / window_s
    cbr_excl_tx = (state_s[:, 1] + state_s[:, 3]) / window_s
    in_window = generated.sum()
    return {
        "density_veh_per_km": load.density_veh_per_km,
        "rate_hz": load.rate_hz,
        "payload_bytes": load.payload_bytes,
        "spacing_m": spacing_m,
        "nodes": nodes,
        "line_m": (nodes - 1) * spacing_m,
        "central_receivers": len(receivers),
        "central_span_m": 2.0 * centre_m,
        "seconds_measured": seconds,
        "warmup_s": warmup_s,
        "bin_edges_m": edges_m.tolist(),
        "distance_m": distance_m,
        "pdr": pdr,
        "packets_per_bin": packets_per_bin,
        "losses": losses,
        "losses_are": (
            "share of the packets sent from that distance lost for each reason: ns-3's PhyRxDrop "
            "reasons, PAYLOAD_DECODE_ERROR (RxError after the header), BELOW_RX_SENSITIVITY (the rest: "
            "discarded by YansWifiChannel before the PHY)"
        ),
        "cbr_mean": float(cbr.mean()),
        "cbr_min": float(cbr.min()),
        "cbr_max": float(cbr.max()),
        "cbr_excl_own_tx": float(cbr_excl_tx.mean()),
        "cbr_counts": "share of the window the PHY state is CCA_BUSY, RX or TX (mean over central receivers)",
        "state_share": {
            name: float(state_s[:, k].mean() / window_s)
            for k, name in enumerate(["IDLE", "CCA_BUSY", "TX", "RX", "SWITCHING", "SLEEP", "OFF"])
            if state_s[:, k].any()
        },
        "state_time_coverage": float(coverage.mean()),
        "packets": int(sum(packets_per_bin)),  # (packet, central receiver) pairs in the PDR bins
        "generated": int(in_window),
        "transmitted": int(transmitted.sum()),
        # Generated vs handed to the PHY in the same window: a few packets either way at the window's
        # edges; clearly positive only if the MAC queue grows or drops (saturation).
        "mac_backlog_share": float(1.0 - transmitted.sum() / in_window) if in_window else 0.0,
        "airtime_us_ns3": 1e6 * float(x.g_txAirS) / max(1, int(x.g_txFrames)),
        "frame_bytes_on_air": load.payload_bytes + 8 + 24 + 4,
        "cpu_s": cpu_s,
        "wall_s": wall_s,
        "_setup": setup,
    }


def add_model(result: dict[str, Any], its_g5: Any) -> None:
    """The project's analytical PDR and CBR at the same distances and traffic, beside ns-3's."""
    curve = its_g5.link_curve(
        distances_m=np.array(result["distance_m"]),
        density_veh_per_m=result["density_veh_per_km"] / 1000.0,
        rate_hz=result["rate_hz"],
        payload_bytes=result["payload_bytes"],
        radio=its_g5.RadioConfig(),
    )
    radio = its_g5.RadioConfig()
    is_instance = dataclasses.is_dataclass(radio) and not isinstance(radio, type)
    result["model_radio"] = dataclasses.asdict(radio) if is_instance else repr(radio)
    result["model_pdr"] = [float(v) for v in curve.pdr]
    result["model_cbr"] = float(curve.cbr)
    result["model_offered_load"] = float(curve.offered_load)
    result["model_losses"] = {
        name: [float(v) for v in getattr(curve, name)]
        for name in ("delta_sen", "delta_rxb", "delta_pro", "delta_col")
    }


def at(distances_m: list[float], values: list[float], d_m: float) -> float:
    """A binned curve read at `d_m` by linear interpolation between bin means."""
    return float(np.interp(d_m, distances_m, values))


def summary(result: dict[str, Any]) -> dict[str, float]:
    """PDR at the report distances, and CBR, from ns-3 and (if present) the model."""
    out: dict[str, float] = {}
    for d in REPORT_DISTANCES_M:
        out[f"pdr_{d:.0f}m"] = at(result["distance_m"], result["pdr"], d)
        if "model_pdr" in result:
            out[f"model_pdr_{d:.0f}m"] = at(result["distance_m"], result["model_pdr"], d)
    out["cbr"] = result["cbr_mean"]
    if "model_cbr" in result:
        out["model_cbr"] = result["model_cbr"]
    return out


def ns3_setup(setup: dict[str, str], version: str) -> dict[str, Any]:
    """The "ns3_setup" record: what was asked for, why, and what the objects report back."""
    loss = fitted_path_loss()
    return {
        "ns3_version": version,
        "propagation_loss": {
            "chain": ["ns3::ThreeLogDistancePropagationLossModel", "ns3::RandomPropagationLossModel"],
            "three_log_distance": loss,
            "why": (
                "ns-3 has no WINNER+ B1; with 1 m effective heights the model's median loss is free "
                "space (exponent 2 from 1 m, ReferenceLoss = free space at 1 m, 5.89 GHz) up to where "
                "it meets 40 log10 d + 7.56 + 2.7 log10 5.89 (Distance1), and that law beyond: "
                "ThreeLogDistance reproduces it exactly (Distance2 unused)"
            ),
            "check_db": {
                f"{d:.0f}m": median_path_loss_db(d) for d in (10.0, 50.0, 81.3, 100.0, 200.0, 300.0, 500.0)
            },
            "shadowing": {
                "model": "ns3::RandomPropagationLossModel",
                "variable": f"ns3::NormalRandomVariable[Mean=0|Variance={SHADOWING_SIGMA_DB**2:g}]",
                "sigma_db": SHADOWING_SIGMA_DB,
                "drawn": "per frame per link (independent, no time or space correlation)",
            },
            "fast_fading": "none",
            "delay": "ns3::ConstantSpeedPropagationDelayModel",
        },
        "error_rate_model": "ns3::NistErrorRateModel",
        "frame_capture": "none (a later, stronger frame is interference once a preamble is locked)",
        "phy": "ns3::YansWifiPhy on ns3::YansWifiChannel, WIFI_STANDARD_80211p",
        "channel": {"number": CHANNEL_NUMBER, "width_mhz": CHANNEL_WIDTH_MHZ, "carrier_hz": CARRIER_HZ},
        "tx_power_dbm": TX_POWER_DBM,
        "antenna_gains_db": 0.0,
        "antenna_height_m": ANTENNA_HEIGHT_M,
        "noise_figure_db": NOISE_FIGURE_DB,
        "noise_dbm": -174.0 + 10.0 * math.log10(CHANNEL_WIDTH_MHZ * 1e6) + NOISE_FIGURE_DB,
        "preamble_detection": {
            "model": "ns3::ThresholdPreambleDetectionModel",
            "minimum_rssi_dbm": SENSING_DBM,
            "snr_threshold_db": PREAMBLE_SNR_DB,
        },
        "cca_sensitivity_dbm": SENSING_DBM,
        "cca_ed_threshold_dbm": SENSING_DBM,
        "cca_why": (
            "ns-3 compares the sum of all signals on the channel with CcaSensitivity whenever a Wi-Fi "
            "frame is on the air (CcaEdThreshold only for non-Wi-Fi energy, so it does not act here); "
            "-85 dBm is the model's sensing threshold and ETSI's CBR threshold"
        ),
        "rx_sensitivity_dbm": RX_SENSITIVITY_DBM,
        "rx_sensitivity_why": (
            "YansWifiChannel discards frames below RxSensitivity + 10 log10(10/20) before the PHY, "
            "also as interference; -105 dBm keeps everything down to -108 dBm (13 dB under the noise)"
        ),
        "rate": f"ns3::ConstantRateWifiManager {WIFI_MODE} (data, control and NonUnicastMode)",
        "mac": "ns3::AdhocWifiMac, no QoS (DCF); broadcast: no ACK, no retry, CW stays at CWmin",
        "queue": "ns3::WifiMacQueue (defaults)",
        "traffic": (
            f"WifiNetDevice::Send to the broadcast address, EtherType 0x{ETHERTYPE:04X}; periodic at "
            f"rate_hz with a random phase and each interval (1 +- {JITTER:g}) / rate_hz, uniform"
        ),
        "read_back": setup,
    }


def plot(results: list[dict[str, Any]], target: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.0, 4.5))
    for res, colour in zip(results, ("tab:blue", "tab:red"), strict=False):
        label = f"{res['density_veh_per_km']:g} veh/km, {res['rate_hz']:g} Hz"
        ax.plot(
            res["distance_m"],
            res["pdr"],
            "o-",
            color=colour,
            ms=3,
            label=f"ns-3: {label}, CBR {res['cbr_mean']:.2f}",
        )
        if "model_pdr" in res:
            ax.plot(
                res["distance_m"],
                res["model_pdr"],
                "--",
                color=colour,
                label=f"model: {label}, CBR {res['model_cbr']:.2f}",
            )
    ax.set_xlabel("transmitter-receiver distance (m)")
    ax.set_ylabel("packet delivery ratio")
    ax.set_xlim(0.0, MAX_DISTANCE_M)
    ax.set_ylim(0.0, 1.02)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="lower left")
    payload = results[0]["payload_bytes"]
    ax.set_title(f"802.11p broadcast, {payload} B, 6 Mb/s, 23 dBm: ns-3 vs analytical model", fontsize=9)
    fig.tight_layout()
    fig.savefig(target, dpi=130)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--json", type=Path, required=True, help="where to write the results")
    parser.add_argument(
        "--seconds",
        type=float,
        default=None,
        help="simulated seconds measured per load (default 10; 2 with --quick)",
    )
    parser.add_argument("--quick", action="store_true", help="a short run: 2 s per load, 1.6 km line")
    parser.add_argument("--png", type=Path, default=None, help="also draw PDR vs distance here")
    parser.add_argument("--line-m", type=float, default=None, help="line length (default 2000 m)")
    parser.add_argument(
        "--centre-m",
        type=float,
        default=50.0,
        help="receivers measured within this distance of the centre (m)",
    )
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args(argv)
    seconds = args.seconds if args.seconds is not None else (2.0 if args.quick else 10.0)
    line_m = args.line_m if args.line_m is not None else (1600.0 if args.quick else 2000.0)
    warmup_s = 0.5  # every sender has sent a few packets; there is no other transient (static nodes)

    _, cppyy = import_ns3()
    cppyy.cppdef(CPP)
    try:
        from importlib.metadata import version

        ns3_version = version("ns3")
    except Exception:  # a build outside pip has no metadata: the version is only informative
        ns3_version = "unknown"
    its_g5 = import_model()

    results: list[dict[str, Any]] = []
    setup: dict[str, str] = {}
    for load in LOADS:
        res = simulate(
            cppyy,
            load,
            seconds=seconds,
            warmup_s=warmup_s,
            line_m=line_m,
            centre_m=args.centre_m,
            seed=args.seed,
        )
        setup = res.pop("_setup")
        if its_g5 is not None:
            try:
                add_model(res, its_g5)
            except Exception as exc:  # the model is being written: a failure must not lose the ns-3 run
                print(f"ns3_crosscheck: model comparison failed for this load: {exc!r}", file=sys.stderr)
        res["summary"] = summary(res)
        results.append(res)
        print(
            f"ns3_crosscheck: {load.density_veh_per_km:g} veh/km at {load.rate_hz:g} Hz: "
            f"{res['cpu_s']:.0f} s CPU, {json.dumps(res['summary'])}",
            file=sys.stderr,
        )

    out = {
        "tool": "tools/ns3_crosscheck.py",
        "loads": results,
        "ns3_setup": ns3_setup(setup, ns3_version),
        "model_available": its_g5 is not None and all("model_pdr" in r for r in results),
    }
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(out, indent=1) + "\n")
    if args.png is not None:
        plot(results, args.png)
    return 0


if __name__ == "__main__":
    sys.exit(main())
