// Mounts Foxglove Studio's App (from @foxglove/studio-base's prebuilt bundle,
// whose exports the bundle puts on window) the way its web app does, with an
// in-memory layout store holding shellflip's layout under the id "shellflip"
// and settings that keep first-run dialogs and telemetry out of the way.
"use strict";
(async () => {
  const LAYOUT_ID = "shellflip";
  const layoutData = await (await fetch("/layout.json")).json();
  const now = new Date().toISOString();
  const layouts = new Map([
    [LAYOUT_ID, {
      id: LAYOUT_ID,
      name: "shellflip",
      permission: "CREATOR_WRITE",
      baseline: { data: layoutData, savedAt: now },
      working: undefined,
      syncInfo: undefined,
    }],
  ]);
  const layoutStorage = {
    list: async () => [...layouts.values()],
    get: async (_namespace, id) => layouts.get(id),
    put: async (_namespace, layout) => { layouts.set(layout.id, layout); return layout; },
    delete: async (_namespace, id) => { layouts.delete(id); },
    migrateUnnamespacedLayouts: async () => {},
    importLayouts: async () => {},
  };

  const settings = new Map([
    ["telemetry.telemetryEnabled", false],
    ["telemetry.crashReportingEnabled", false],
    ["updates.enabled", false],
    ["hideSignInPrompt", true],
    ["launchPreference", "web"],
    ["ui.open-dialog-startup", false],
    ["timezone", "UTC"],
    ["colorScheme", "light"],
  ]);
  const listeners = new Map();
  const appConfiguration = {
    get: (key) => settings.get(key),
    set: async (key, value) => {
      settings.set(key, value);
      for (const cb of listeners.get(key) ?? []) cb(value);
    },
    addChangeListener: (key, cb) => {
      if (!listeners.has(key)) listeners.set(key, new Set());
      listeners.get(key).add(cb);
    },
    removeChangeListener: (key, cb) => listeners.get(key)?.delete(cb),
  };

  const studio = window;
  await studio.initI18n();
  const dataSources = [
    new studio.RemoteDataSourceFactory(),
    new studio.FoxgloveWebSocketDataSourceFactory(),
    new studio.McapLocalDataSourceFactory(),
  ];
  const app = React.createElement(studio.App, {
    deepLinks: [window.location.href],
    appConfiguration,
    dataSources,
    layoutStorage,
    extensionLoaders: [],
    enableLaunchPreferenceScreen: false,
    enableGlobalCss: true,
  });
  ReactDOM.render(app, document.getElementById("root"));
})().catch((e) => {
  document.body.setAttribute("data-host-error", String(e && e.stack ? e.stack : e));
  console.error("host:", e);
});
